"""The paper's own numbers (Tables I and II, Sec. V-A and V-E): the only numbers the report does not
measure."""

from __future__ import annotations

#: Table II of the paper (E per held-out environment), FR106 is the fifth column.
PAPER_TABLE2_ENVS = ("Intel A", "Intel B", "FR079 A", "FR079 B", "FR106")
PAPER_TABLE2 = {
    "ours": (4.30, 0.45, 2.62, 2.39, 5.29, 3.01),
    "density": (4.95, 0.53, 3.03, 2.74, 7.99, 3.85),
    "always": (6.18, 1.36, 5.75, 4.87, 10.30, 5.69),
    "equidistant": (7.09, 1.80, 7.12, 5.84, 10.59, 6.49),
    "random": (6.65, 4.93, 7.68, 7.34, 13.07, 7.93),
    "never": (14.32, 10.24, 15.58, 14.64, 26.67, 16.29),
}
#: E relative to Never in the paper (Table II averages): how much each deployment gains there.
PAPER_RATIOS = {a: v[-1] / PAPER_TABLE2["never"][-1] for a, v in PAPER_TABLE2.items() if a != "never"}
#: Our environments in the order of the paper's columns (FR101 stands in for FR106).
TABLE2_REAL = ("intel-a", "intel-b", "fr079-a", "fr079-b", "fr101")
#: Sec. V-E, Victoria Park: E per approach.
PAPER_VICTORIA_PARK = {"ours": 10.0, "equidistant": 20.0, "always": 26.0, "random": 78.0, "never": 130.0}
#: Table I (real robot, ten runs): E, translational error [m], rotational error [rad].
PAPER_TABLE1 = {
    "ours": {"E": 19.30, "trans_err": 0.88, "rot_err": 0.09},
    "never": {"E": 23.10, "trans_err": 3.68, "rot_err": 0.24},
}
#: Sec. V-A: learning took 2,800 episodes in 37.48 minutes (multi-threaded, Intel Core i7 2.8 GHz).
PAPER_LEARNING = {"episodes": 2800, "minutes": 37.48}
#: Sec. V and V-B: the simulated robot's markers and the radius of its circular landmark detector.
PAPER_ROBOT = {"markers": 5, "radius": 2.0}
