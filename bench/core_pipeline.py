"""The shenoy2022 preset without its Fig. 15 sweeps and without cross-validation (bench/paper,
bench/workers): the same document, those parameters removed.
  core_pipeline.py PRESET.json OUT.json"""
import json
import sys


def strip(params):
    for key in ("sweep", "cv"):
        params.pop(key, None)
    for value in params.values():
        if isinstance(value, dict):
            strip(value)


doc = json.load(open(sys.argv[1]))
for step in doc["steps"]:
    strip(step["params"])
doc["name"] = "shenoy2022-core"
doc["description"] = "shenoy2022 without the Fig. 15 sweeps and without cross-validation"
json.dump(doc, open(sys.argv[2], "w"), indent=1)
