"""A sweep's file names and cluster timeouts, without imports: the CLI's option defaults
(``flexarm --help`` does not import numpy, pydantic or the sweep engine for them)."""

PLAN_FILE, JOURNAL_FILE, TABLE_FILE = "plan.json", "runs.jsonl", "results.parquet"
#: Default bound on reaching a scheduler and its handshake, s (``--connect-timeout``).
CONNECT_TIMEOUT_S = 10.0
#: How long a sweep waits with no worker (none joined, or all gone) before it stops, s.
WORKER_TIMEOUT_S = 60.0
