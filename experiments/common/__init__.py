"""What every experiment driver shares, one module per concern:

- `cli`: the command line and the config (TOML with a ``[quick]`` table, ``--set`` overrides);
- `settings`: the config tables the drivers share (evaluation, replication, robust back end, rule search,
  paired critic, timing);
- `runs`: one evaluation run (`runs.Task`), its journal row, and running tasks on an executor, resumably;
- `evaluation`: the tasks of an evaluation and the summaries of their rows;
- `learning`: learning a policy through ``lmslam.learn`` (resumable);
- `environments`: real maps when available, else procedural buildings;
- `experiment`: the driver skeleton (`experiment.Experiment`), the estimate, `experiment.main`;
- `variants`: the skeleton of the sweeps over variants of the episode (`variants.VariantSweep`);
- `cache`: replays kept in the results folder, keyed by what they depend on (`cache.ReplayCache`);
- `tables`: the Markdown tables of every driver's table.md.

A driver is a subclass of ``Experiment``: ``plan()`` lists its learning runs and evaluation runs (cheap:
nothing is run), ``run(executor)`` does the work and writes ``results/<name>/``.
"""
