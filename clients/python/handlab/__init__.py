"""HandLab from Python: participants, recordings, samples, joint angles, analysis jobs and live
streams of a HandLab server, over its REST API, with the standard library only.

    import handlab
    lab = handlab.Client("http://127.0.0.1:8080", token)
    sessions = lab.import_recording("recording.long.csv")
    job = lab.submit_job("pca", sessions=sessions)
    result = job.wait(progress=lambda f, m: print(f"{f:4.0%} {m}"))
"""

from .client import Client, Event, HandLabError, Job, JobFailed, ProblemError

__all__ = ["Client", "Event", "HandLabError", "Job", "JobFailed", "ProblemError"]
__version__ = "0.1.0"
