"""The optimal-control bound of depth tracking (issue 23): solve, replay, report."""
