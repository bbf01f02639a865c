"""The background work of a tab (comparison runs, sweeps), on the shared ``app.jobs`` runner."""
