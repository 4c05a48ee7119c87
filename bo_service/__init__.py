"""Bayesian optimisation of the detector's augmentation parameters against landing success.

One idea per module (imported lazily: ``import bo_service`` stays cheap for the CLI):

- ``config``: ``StudyConfig`` (configs/study.yaml), what a resumed study may change.
- ``journal``: ``StudyStore``, the study directory: settings + append-only JSONL journal.
- ``optimiser``: ``plan_batch``, GP-UCB suggestions as a pure function of the journal.
- ``objectives``: aggregation over conditions, binomial noise, Wilson intervals, the synthetic bump.
- ``landing`` / ``jobs``: the evaluation job (train, then a campaign per condition), idempotent.
- ``executors``: a local pool of K jobs, or Ray.
- ``runner``: ``run_study``, the loop with its stopping rules.
- ``analysis`` / ``plots``: status, best point, posterior contours, robust region, baseline-vs-best table.
- ``experiment*``: the paper's protocol (baseline, study, validation, report) and ``reproduce``.
"""
