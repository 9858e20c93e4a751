"""Floor 7, what finished runs say: reopening a run, summaries over seeds, the paper's reports.

Reads what the engine wrote; reruns nothing but an elite's replay.
"""
