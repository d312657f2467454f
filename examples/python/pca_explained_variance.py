"""Import a recording and reproduce the paper's PCA (SPEC §5): the explained variance ratio of
each principal component of the pooled participants' exponential maps.

    PYTHONPATH=DIR python3 examples/python/pca_explained_variance.py URL TOKEN RECORDING

RECORDING: a long or wide CSV (SPEC §8), gzipped or not, or an XDF file. Prints one line per
component, `PCk  ratio  cumulative`, and writes the scree figure to scree.png.
"""

import sys

import handlab


def main(url, token, recording):
    lab = handlab.Client(url, token)
    sessions = lab.import_recording(recording)
    print(f"imported {len(sessions)} sessions: {sessions}")
    job = lab.submit_job("pca", sessions=sessions, params={"by": "pooled", "groups": ["combined"]})
    result = job.wait(progress=lambda fraction, message: print(f"  {fraction:4.0%} {message}"))
    pooled = next(r for r in result["results"] if r["participant"] == "all")
    for k, (ratio, cumulative) in enumerate(zip(pooled["explained_variance_ratio"],
                                                pooled["cumulative"]), start=1):
        print(f"PC{k:<3d} {ratio:.12f} {cumulative:.12f}")
    job.figure("scree", "png", path="scree.png")
    print("scree figure: scree.png")


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    main(*sys.argv[1:])
