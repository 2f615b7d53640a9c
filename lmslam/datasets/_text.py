"""Shared machinery of the line-based readers: tokenising, strict vectorised conversion, and the checks
(one trajectory, known poses, magnitudes, usable covariances) that turn a bad line into one
``DataFormatError``.

Every line is read once and each tag's rows are converted as one numpy block; only when a block fails
does a per-row pass run, to name the offending line.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from lmslam.datasets.types import LandmarkDataset
from lmslam.errors import DataFormatError, MissingDataError
from lmslam.geometry import adjoint, inverse, range_bearing_jacobian, to_range_bearing

#: Largest magnitude accepted for a coordinate, a measurement or a standard deviation (metres or radians).
#: A million km is beyond any robot's world, yet float64 still resolves 1.2e-7 there (so poses and wrapped
#: angles keep their digits) and squares such as ranges and variances (<= 1e18) stay far from overflow;
#: its reciprocal is the closest range with a bearing, keeping the bearing variance sigma^2 / r^2 finite.
MAX_MAGNITUDE = 1e9
#: Largest condition number accepted for the correlation matrix of a file's covariance or information
#: matrix, eps**-0.5 = 2**26. Scaled to unit diagonal, because inverting and factorising a symmetric
#: positive-definite matrix loses only the digits its correlations cost (van der Sluis: sigmas of very
#: different sizes cost none). An inverse is off by about cond * eps, and each matrix is inverted twice on
#: its way (g2o information to covariance here and back in gtsam; an ISAM covariance to information, then
#: factorised in the solve), so the result keeps digits only while cond**2 * eps < 1.
MAX_CONDITION = float(np.finfo(np.float64).eps) ** -0.5


@dataclass(frozen=True)
class Records:
    """The rows of one tag: their 1-based line numbers and their fields (tag removed), as strings."""

    tag: str
    lines: NDArray[np.int64]
    fields: NDArray[np.str_]  # (k, n_fields)

    def __len__(self) -> int:
        return len(self.lines)


def read_records(
    path: Path,
    schema: dict[str, int],
    ignored: frozenset[str] = frozenset(),
    hints: dict[str, str] | None = None,
) -> dict[str, Records]:
    """Split ``path`` into per-tag records; ``schema`` maps each known tag to its number of fields.

    Blank lines and lines starting with ``#`` are skipped; tags in ``ignored`` are accepted and dropped. An
    unknown tag in ``hints`` (the tag of another format, say) is refused with that hint.
    """
    if not path.is_file():
        raise MissingDataError(f"{path}: no such data file")
    try:
        text = path.read_text(encoding="utf-8-sig")  # a byte-order mark, as some editors write, is not data
    except UnicodeDecodeError as exc:
        raise DataFormatError(path, None, f"not a text file ({exc.reason})") from None
    rows: dict[str, tuple[list[int], list[list[str]]]] = {tag: ([], []) for tag in schema}
    seen_data = False
    for number, line in enumerate(text.splitlines(), start=1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        tag = parts[0]
        seen_data = True
        if tag in ignored:
            continue
        if tag not in schema:
            known = ", ".join(sorted(schema))
            hint = f": {hints[tag]}" if hints and tag in hints else ""
            raise DataFormatError(path, number, f"unknown tag {tag!r} (expected one of {known}){hint}")
        if len(parts) - 1 != schema[tag]:
            raise DataFormatError(
                path, number, f"{tag} needs {schema[tag]} fields after the tag, got {len(parts) - 1}"
            )
        rows[tag][0].append(number)
        rows[tag][1].append(parts[1:])
    if not seen_data:
        raise DataFormatError(path, None, "empty file (no data lines)")
    return {
        tag: Records(
            tag, np.array(nums, dtype=np.int64), np.array(fields, dtype=np.str_).reshape(-1, schema[tag])
        )
        for tag, (nums, fields) in rows.items()
    }


def _convert(path: Path, rec: Records, cols: slice, dtype: type, what: str) -> NDArray:
    block = rec.fields[:, cols]
    try:
        out: NDArray = block.astype(dtype)
    except (ValueError, OverflowError):
        for number, row in zip(rec.lines, block, strict=True):
            try:
                row.astype(dtype)
            except (ValueError, OverflowError):
                bad = next(str(v) for v in row if not _parses(v, dtype))
                raise DataFormatError(path, int(number), f"{rec.tag}: {bad!r} is not {what}") from None
        raise  # pragma: no cover - a block fails only if some row does
    if dtype is np.float64:
        finite = np.isfinite(out).all(axis=1)
        if not finite.all():
            number = int(rec.lines[np.argmin(finite)])
            raise DataFormatError(path, number, f"{rec.tag}: non-finite number")
    return out


def _parses(value: str, dtype: type) -> bool:
    try:
        np.array(value).astype(dtype)
    except (ValueError, OverflowError):
        return False
    return True


def ids(path: Path, rec: Records, cols: slice) -> NDArray[np.int64]:
    """Integer id columns of ``rec``, each >= 0: refused at its own line, where a negative one would be
    taken as the first pose and reported, wrongly, where the trajectory breaks."""
    out = _convert(path, rec, cols, np.int64, "an integer id")
    neg = out < 0
    refuse_first(path, rec.lines, np.asarray(neg.any(axis=1)),
                 lambda k: f"{rec.tag}: id {out[k][neg[k]][0]} is negative; ids must be >= 0")  # fmt: skip
    return out


def numbers(path: Path, rec: Records, cols: slice) -> NDArray[np.float64]:
    """Finite float columns of ``rec``."""
    return _convert(path, rec, cols, np.float64, "a number")


def coordinates(path: Path, rec: Records, cols: slice) -> NDArray[np.float64]:
    """Float columns of ``rec`` in metres or radians, bounded by :data:`MAX_MAGNITUDE`."""
    out = numbers(path, rec, cols)
    big = np.abs(out) > MAX_MAGNITUDE
    if big.any():
        k = int(np.argmax(big.any(axis=1)))
        bad = rec.fields[k, cols][np.argmax(big[k])]
        raise DataFormatError(
            path,
            int(rec.lines[k]),
            f"{rec.tag}: {str(bad)!r} exceeds {MAX_MAGNITUDE:g} in magnitude (metres or radians)",
        )
    return out


def vertices(
    path: Path, rec: Records, n_values: int, taken: NDArray[np.int64] | None = None
) -> NDArray[np.int64]:
    """The ids of vertex lines ``id v1 .. vn`` (their values, initial guesses, are checked and dropped); an id
    defined twice, or already one of ``taken`` (a file with one id space), is refused at its line."""
    ids_ = ids(path, rec, slice(0, 1))[:, 0]
    coordinates(path, rec, slice(1, 1 + n_values))
    before = np.zeros(0, dtype=np.int64) if taken is None else taken
    all_ids = np.concatenate([before, ids_])
    order = np.argsort(all_ids, kind="stable")
    dup = np.flatnonzero(all_ids[order][1:] == all_ids[order][:-1])
    if len(dup):
        k = int(order[dup + 1].min()) - len(before)
        raise DataFormatError(path, int(rec.lines[k]), f"{rec.tag} id {ids_[k]} is already defined")
    return ids_


def upper_to_symmetric(upper: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    """Row-major upper triangles ``(k, n(n+1)/2)`` to symmetric matrices ``(k, n, n)``."""
    rows, cols = np.triu_indices(n)
    out = np.zeros((len(upper), n, n))
    out[:, rows, cols] = upper
    out[:, cols, rows] = upper
    return out


def symmetric_to_upper(mats: NDArray[np.floating]) -> NDArray[np.floating]:
    """Inverse of :func:`upper_to_symmetric`."""
    rows, cols = np.triu_indices(mats.shape[-1])
    return mats[:, rows, cols]


def refuse_first(
    path: Path, lines: NDArray[np.int64], bad: NDArray[np.bool_], why: Callable[[int], str]
) -> None:
    """Raise at the first row ``k`` that is ``bad``, with ``why(k)``; the covariance checks' common end."""
    if bad.any():
        k = int(np.argmax(bad))
        raise DataFormatError(path, int(lines[k]), why(k))


def covariances(
    path: Path, lines: NDArray[np.int64], mats: NDArray[np.float64], what: str, *, information: bool
) -> NDArray[np.float64]:
    """The covariances of the file's symmetric ``mats`` (information matrices, inverted, if ``information``).

    Raises at the first line whose matrix is not positive definite, has no finite inverse, is numerically
    singular (:data:`MAX_CONDITION`) or allows a standard deviation beyond :data:`MAX_MAGNITUDE`.
    """
    if len(mats) == 0:
        return mats
    eig = np.linalg.eigvalsh(mats)  # ascending
    low, high = eig[:, 0], eig[:, -1]
    refuse_first(path, lines, low <= 0.0, lambda k: f"{what} is not positive definite")
    inverse = "covariance" if information else "information"
    refuse_first(path, lines, low < 1.0 / np.finfo(np.float64).max,
                  lambda k: f"{what} has no finite {inverse}: its eigenvalue {low[k]:.3g} overflows when "
                            "inverted")  # fmt: skip
    scale = 1.0 / np.sqrt(np.diagonal(mats, axis1=1, axis2=2))
    corr = np.linalg.eigvalsh(mats * scale[:, :, None] * scale[:, None, :])
    low_c, high_c = corr[:, 0], corr[:, -1]  # compared by product: low_c may round to 0
    refuse_first(path, lines, high_c / MAX_CONDITION > low_c,
                  lambda k: f"{what} is numerically singular: its correlations' condition number "
                            f"{high_c[k] / low_c[k]:.3g} exceeds {MAX_CONDITION:.3g}")  # fmt: skip
    sigma = 1.0 / np.sqrt(low) if information else np.sqrt(high)  # the widest standard deviation
    refuse_first(path, lines, sigma > MAX_MAGNITUDE,
                  lambda k: f"{what} is too weak: a standard deviation of {sigma[k]:.3g} exceeds "
                            f"{MAX_MAGNITUDE:g}")  # fmt: skip
    return np.linalg.inv(mats).astype(np.float64) if information else mats


@dataclass(frozen=True)
class PoseGraph:
    """A file's pose-to-pose edges as one trajectory: its pose ids in order, the odometry from each pose to
    the next, and every other edge as a loop closure between two pose indices (``loop_z``: the second pose
    in the frame of the first, as the file wrote it)."""

    pose_ids: NDArray[np.int64]  # (N,)
    odometry: NDArray[np.float64]  # (N-1, 3)
    odometry_cov: NDArray[np.float64]  # (N-1, 3, 3)
    loop_pose: NDArray[np.int64]  # (K, 2)
    loop_z: NDArray[np.float64]  # (K, 3)
    loop_cov: NDArray[np.float64]  # (K, 3, 3)


def pose_graph(
    path: Path,
    rec: Records,
    edges: NDArray[np.int64],
    z: NDArray[np.float64],
    cov: NDArray[np.float64],
    vertices: tuple[Records, NDArray[np.int64]] | None = None,
) -> PoseGraph:
    """Edges ``edges[k] = (i, j)`` (pose j in the frame of pose i: ``z[k]``, covariance ``cov[k]``) as one
    trajectory through the poses in ascending id, which is how data sets number them in time.

    The first edge in file order between two consecutive poses is the odometry from one to the next; one
    written backwards (from the later pose) is inverted, its covariance carried over by the adjoint. Every
    other edge is a loop closure. ``vertices`` (the pose vertex lines and their ids), in a format that has
    them, add poses that no edge names, and the edges must name only those when there are any. A pose that
    no edge links to the one before it is refused at the line that first names it.
    """
    src, dst = edges[:, 0], edges[:, 1]
    v_ids, v_lines = np.zeros(0, np.int64), np.zeros(0, np.int64)
    if vertices is not None:
        v_rec, v_ids = vertices
        v_lines = v_rec.lines
        if len(v_ids) == 0 and len(rec) == 0:
            raise DataFormatError(path, None, f"no {v_rec.tag} or {rec.tag} lines: the data set has no poses")
        if len(rec) == 0 and len(v_ids) > 1:
            raise DataFormatError(path, int(v_lines[1]), f"several poses but no {rec.tag} odometry")
        if len(v_ids):  # without vertices the edges themselves name the poses
            why = f"{rec.tag} to unknown pose {{id}} (with {v_rec.tag} lines, every pose needs one; or"
            for col in (src, dst):
                lookup(path, rec.lines, v_ids, col, why + " leave them all out)")
    refuse_first(path, rec.lines, src == dst,
                 lambda k: f"{rec.tag} {src[k]} -> {dst[k]} joins a pose to itself")  # fmt: skip
    ids = np.unique(np.concatenate([v_ids, src, dst]))
    a, b = np.searchsorted(ids, src), np.searchsorted(ids, dst)
    low = np.minimum(a, b)
    links = np.flatnonzero(np.abs(a - b) == 1)
    steps, first = np.unique(low[links], return_index=True)  # the first edge in file order of each step
    odo = links[first]
    if len(steps) < len(ids) - 1:
        k = int(np.flatnonzero(np.isin(np.arange(len(ids) - 1), steps, invert=True))[0])
        later, earlier = ids[k + 1], ids[k]
        named = np.concatenate([rec.lines[(src == later) | (dst == later)], v_lines[v_ids == later]])
        raise DataFormatError(
            path,
            int(named.min()),
            f"pose {later} is not linked to pose {earlier}, the pose before it, by any {rec.tag}: lmslam "
            "replays one trajectory through the poses in ascending id, each linked to the next by odometry",
        )
    backwards = a[odo] > b[odo]
    odometry, odometry_cov = z[odo].copy(), cov[odo].copy()
    if backwards.any():
        ad = adjoint(z[odo][backwards])
        odometry[backwards] = inverse(z[odo][backwards])
        odometry_cov[backwards] = ad @ cov[odo][backwards] @ ad.transpose(0, 2, 1)
    loops = np.setdiff1d(np.arange(len(src)), odo)  # file order
    return PoseGraph(
        ids, odometry, odometry_cov, np.column_stack([a[loops], b[loops]]), z[loops], cov[loops]
    )


def lookup(
    path: Path, lines: NDArray[np.int64], known: NDArray[np.int64], wanted: NDArray[np.int64], why: str
) -> NDArray[np.int64]:
    """Positions of ``wanted`` ids in ``known`` (distinct ids); the first unknown one raises ``why``."""
    order = np.argsort(known)
    pos = np.searchsorted(known[order], wanted)
    pos = np.minimum(pos, max(len(known) - 1, 0))
    found = known[order][pos] == wanted if len(known) else np.zeros(len(wanted), dtype=bool)
    if not found.all():
        k = int(np.argmin(found))
        raise DataFormatError(path, int(lines[k]), why.format(id=wanted[k]))
    return order[pos]


def xy_to_range_bearing(
    path: Path, lines: NDArray[np.int64], xy: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Range-bearing of body-frame points and the Jacobian that carries their covariance over."""
    rb = to_range_bearing(xy)
    refuse_first(path, lines, rb[:, 0] < 1.0 / MAX_MAGNITUDE,
                  lambda k: f"observation at range {rb[k, 0]:.3g} m has no bearing "
                            f"(closer than {1.0 / MAX_MAGNITUDE:g} m)")  # fmt: skip
    return rb, range_bearing_jacobian(xy)


def assemble(
    path: Path,
    graph: PoseGraph,
    obs: Records,
    obs_pose_ids: NDArray[np.int64],
    obs_landmark: NDArray[np.int64],
    obs_z: NDArray[np.float64],
    obs_cov: NDArray[np.float64],
) -> LandmarkDataset:
    """Map observation pose ids to pose indices, sort observations by pose, and build the data set."""
    index = lookup(path, obs.lines, graph.pose_ids, obs_pose_ids, "observation from unknown pose {id}")
    order = np.argsort(index, kind="stable")
    return LandmarkDataset(
        name=path.stem,
        path=path,
        odometry=graph.odometry,
        odometry_cov=graph.odometry_cov,
        obs_pose=index[order],
        obs_landmark=obs_landmark[order],
        obs_z=obs_z[order],
        obs_cov=obs_cov[order],
        pose_ids=graph.pose_ids,
        loop_pose=graph.loop_pose,
        loop_z=graph.loop_z,
        loop_cov=graph.loop_cov,
    )
