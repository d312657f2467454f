"""The handlab client against a running server (tests/clients/python_client.py starts one and
sets HANDLAB_URL, HANDLAB_TOKEN (admin), HANDLAB_VIEWER_TOKEN and HANDLAB_TEST_DATA). Expected
values come from the test files themselves and the reference pipeline's oracle (numpy, scipy,
scikit-learn), never from HandLab."""

import csv
import gzip
import json
import math
import os
import shutil
import struct
import tempfile
import unittest

import handlab

URL = os.environ["HANDLAB_URL"]
TOKEN = os.environ["HANDLAB_TOKEN"]
DATA = os.environ["HANDLAB_TEST_DATA"]
SMALL = os.path.join(DATA, "vectors", "pipeline_small")
LONG_CSV = os.path.join(SMALL, "recording.long.csv")

try:
    import numpy
except ImportError:
    numpy = None

# SPEC §1: the fifteen joints in order; a display DoF's Euler angle is roll (rotation), yaw
# (abduction) or pitch (flexion), the oracle's (roll, yaw, pitch) triple.
JOINTS = ["T_CMC", "T_MCP", "T_IP", "I_MCP", "I_PIP", "I_DIP", "M_MCP", "M_PIP", "M_DIP",
          "R_MCP", "R_PIP", "R_DIP", "L_MCP", "L_PIP", "L_DIP"]
AXIS = {"rotation": 0, "abduction": 1, "flexion": 2}


def read_long_csv(path):
    """{(participant, movement, trial): {frame: {station: (w, x, y, z)}}} as the file says."""
    out = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            key = (row["participant"], row["movement"], int(row["trial"]))
            frame = out.setdefault(key, {}).setdefault(int(row["frame"]), {})
            frame[int(row["station"])] = tuple(float(row[c]) for c in ("qw", "qx", "qy", "qz"))
    return out


def xdf_file(path, trials):
    """An XDF file (the XDF 1.0 specification): a tracker stream of 64 float32 channels
    labelled s1_qw … s16_qz and a marker stream, `trials` as (movement, repetition, samples), each
    sample a list of 16 (w, x, y, z). Returns the float32 values as Python floats."""
    def chunk(tag, content):
        return b"\x04" + struct.pack("<IH", len(content) + 2, tag) + content

    def header(stream, xml):
        return chunk(2, struct.pack("<I", stream) + b'<?xml version="1.0"?><info>' + xml.encode()
                     + b"</info>")

    def stamp(t):
        return b"\x08" + struct.pack("<d", t)

    labels = "".join(f"<channel><label>s{s}_q{c}</label></channel>"
                     for s in range(1, 17) for c in "wxyz")
    out = [b"XDF:", chunk(1, b'<?xml version="1.0"?><info><version>1.0</version></info>'),
           header(1, "<name>Liberty</name><channel_count>64</channel_count><nominal_srate>100"
                     "</nominal_srate><channel_format>float32</channel_format><desc><channels>"
                     + labels + "</channels></desc>"),
           header(2, "<name>markers</name><channel_count>1</channel_count><nominal_srate>0"
                     "</nominal_srate><channel_format>string</channel_format>")]
    floats, t = [], 1.0

    def marker(text):
        return chunk(3, struct.pack("<IBB", 2, 1, 1) + stamp(t) + bytes([1, len(text)]) + text)

    for movement, repetition, samples in trials:
        out.append(marker(f"trial_start {movement} {repetition}".encode()))
        body = struct.pack("<IBI", 1, 4, len(samples))
        for sample in samples:
            t += 0.01
            values = struct.pack("<64f", *[v for q in sample for v in q])
            floats.append(struct.unpack("<64f", values))
            body += stamp(t) + values
        out.append(chunk(3, body))
        t += 0.005
        out.append(marker(b"trial_end"))
        t += 0.5
    with open(path, "wb") as f:
        f.write(b"".join(out))
    return floats


class ClientTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.lab = handlab.Client(URL, TOKEN)
        cls.sessions = cls.lab.import_recording(LONG_CSV)
        cls.recording = read_long_csv(LONG_CSV)

    def trial_of(self, participant, movement, repetition=1):
        code = {p["id"]: p["code"] for p in self.lab.participants()}
        for session in self.sessions:
            for t in self.lab.trials(session=session):
                s = next(s for s in self.lab.sessions() if s["id"] == t["session_id"])
                if (code[s["participant_id"]], t["movement"], t["repetition"]) == \
                        (participant, movement, repetition):
                    return t
        self.fail(f"no trial {participant} {movement} {repetition}")

    def test_the_version_needs_no_token(self):
        self.assertEqual(handlab.Client(URL).version()["name"], "handlab")

    def test_no_server_is_a_handlab_error(self):
        with self.assertRaises(handlab.HandLabError) as caught:
            handlab.Client("http://127.0.0.1:9", TOKEN, timeout=5).participants()
        self.assertIn("no answer from http://127.0.0.1:9", str(caught.exception))

    def test_marks_in_a_recorded_trial_come_back_by_trial_time(self):
        trial = self.trial_of("P01", "O2")["id"]
        self.lab.mark(trial, "second", trial_time_s=0.3)
        first = self.lab.mark(trial, "first", trial_time_s=0.1)
        self.assertEqual(first["trial_time_s"], 0.1)
        self.assertEqual([e["label"] for e in self.lab.trial_events(trial)], ["first", "second"])
        with self.assertRaises(handlab.ProblemError) as caught:  # not being recorded: a time
            self.lab.mark(trial, "now")
        self.assertEqual(caught.exception.status, 409)

    def test_an_import_makes_a_session_per_participant_and_its_trials(self):
        self.assertEqual(len(self.sessions), 2)  # P01 and P02
        codes = {p["code"] for p in self.lab.participants()}
        self.assertLessEqual({"P01", "P02"}, codes)
        trials = [t for s in self.sessions for t in self.lab.trials(session=s)]
        self.assertEqual(sorted((t["movement"], t["repetition"]) for t in trials),
                         sorted((m, r) for (_, m, r) in self.recording))
        self.assertTrue(all(t["frame_count"] == 40 and t["status"] == "done" for t in trials))

    def check_samples(self, samples, want):
        frames = sorted(want)
        self.assertEqual(samples["frames"], len(frames))
        for i, frame in enumerate(frames):
            for station in range(1, 17):
                got = [float(v) for v in samples["quaternions"][i][station - 1]]
                for g, w in zip(got, want[frame][station]):
                    self.assertAlmostEqual(g, w, delta=1e-12)

    def test_samples_are_the_files_quaternions_as_lists(self):
        lab = handlab.Client(URL, TOKEN, numpy=False)
        trial = self.trial_of("P02", "O2")
        samples = lab.samples(trial["id"])
        self.assertIsInstance(samples["quaternions"], list)
        self.check_samples(samples, self.recording[("P02", "O2", 1)])

    @unittest.skipIf(numpy is None, "numpy is not installed")
    def test_samples_are_the_files_quaternions_as_numpy_arrays(self):
        trial = self.trial_of("P01", "P1")
        samples = self.lab.samples(trial["id"])
        self.assertEqual(samples["quaternions"].shape, (40, 16, 4))
        self.assertEqual(samples["t"].shape, (40,))
        self.check_samples(samples, self.recording[("P01", "P1", 1)])

    def test_joint_angles_are_the_oracles_filtered_euler_angles(self):
        with open(os.path.join(SMALL, "oracle_steps.json")) as f:
            euler = json.load(f)["steps"]["euler_xzy_deg"]  # frames of the file, in its order
        order = list(self.recording)  # (participant, movement, trial) in the file's order
        lab = handlab.Client(URL, TOKEN, numpy=False)
        code = {p["id"]: p["code"] for p in lab.participants()}
        compared = 0
        for session in self.sessions:
            participant = code[next(s for s in lab.sessions() if s["id"] == session)["participant_id"]]
            for trial in lab.joints(session, filter_hz=5):
                first = order.index((participant, trial["movement"], trial["repetition"])) * 40
                self.assertEqual(len(trial["t"]), 40)
                for name, series in trial["dof_deg"].items():
                    joint, _, kind = name.rpartition("_")
                    j = JOINTS.index(joint)
                    for k, v in enumerate(series):
                        self.assertAlmostEqual(v, euler[first + k][j][AXIS[kind]], delta=1e-6)
                        compared += 1
        self.assertEqual(compared, 4 * 40 * 21)

    def test_a_gzipped_recording_imports_the_same_samples(self):
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "recording.long.csv.gz")
            with open(LONG_CSV, "rb") as src, gzip.open(path, "wb") as dst:
                shutil.copyfileobj(src, dst)
            sessions = self.lab.import_recording(path)
        self.assertEqual(len(sessions), 2)
        trial = next(t for t in self.lab.trials(session=sessions[1]) if t["movement"] == "O2")
        self.check_samples(self.lab.samples(trial["id"]), self.recording[("P02", "O2", 1)])

    def test_an_xdf_recording_imports_its_marked_trials(self):
        angle = [0.01 * i for i in range(10)]
        quats = [[(math.cos(a + s / 10), math.sin(a + s / 10), 0.0, 0.0) for s in range(16)]
                 for a in angle]
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "session.xdf")
            floats = xdf_file(path, [("P1", 1, quats[:5]), ("O2", 1, quats[5:])])
            sessions = self.lab.import_recording(path, participant="XDF1")
            with self.assertRaises(handlab.ProblemError) as caught:  # the file names nobody
                self.lab.import_recording(path)
            self.assertEqual(caught.exception.problem["field"], "participant")
            one = self.lab.import_recording(path, participant="XDF1", movement="P3", repetition=2)
        self.assertEqual([(t["movement"], t["repetition"], t["frame_count"])
                          for t in self.lab.trials(session=one[0])], [("P3", 2, 10)])
        self.assertEqual(len(sessions), 1)
        trials = self.lab.trials(session=sessions[0])
        self.assertEqual([(t["movement"], t["frame_count"]) for t in trials], [("P1", 5), ("O2", 5)])
        got = [q for t in trials for q in handlab.Client(URL, TOKEN, numpy=False)
               .samples(t["id"])["quaternions"]]
        self.assertEqual([[v for q in frame for v in q] for frame in got], [list(f) for f in floats])

    def test_a_bad_file_raises_a_problem_naming_its_line_and_stores_nothing(self):
        before = len(self.lab.sessions())
        with open(LONG_CSV) as f:
            lines = f.readlines()
        lines[7] = lines[7].replace(lines[7].split(",")[7], "one")  # qx of the 8th line
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "bad.long.csv")
            with open(path, "w") as f:
                f.writelines(lines)
            with self.assertRaises(handlab.ProblemError) as caught:
                self.lab.import_recording(path)
        e = caught.exception
        self.assertEqual(e.status, 400)
        self.assertEqual(e.problem["line"], 8)
        self.assertEqual(e.problem["field"], "qx")
        self.assertIn("line 8", str(e))
        self.assertIn("bad.long.csv:8:", e.problem["detail"])  # the file's own name
        self.assertEqual(len(self.lab.sessions()), before)

    def test_refusals_raise_problem_errors(self):
        with self.assertRaises(handlab.ProblemError) as caught:
            self.lab.create_participant("P01")  # imported already
        self.assertEqual(caught.exception.status, 409)
        with self.assertRaises(handlab.ProblemError) as caught:
            self.lab.create_participant("no spaces allowed")
        self.assertEqual(caught.exception.status, 422)
        self.assertEqual(caught.exception.problem["pointer"], "/code")
        viewer = handlab.Client(URL, os.environ["HANDLAB_VIEWER_TOKEN"])
        with self.assertRaises(handlab.ProblemError) as caught:
            viewer.samples(self.trial_of("P01", "P1")["id"])  # samples need an analyst
        self.assertEqual(caught.exception.status, 403)
        with self.assertRaises(handlab.ProblemError) as caught:
            handlab.Client(URL, "not-a-token").participants()
        self.assertEqual(caught.exception.status, 401)
        with self.assertRaises(handlab.ProblemError) as caught:
            self.lab.trial(999999)
        self.assertEqual(caught.exception.status, 404)

    def test_lists_follow_every_page(self):
        for i in range(3):
            self.lab.create_participant(f"PAGE{i}")
        got = self.lab.all("/api/v1/participants", limit=1)  # one a page
        self.assertEqual([p["code"] for p in got], [p["code"] for p in self.lab.participants()])
        self.assertLessEqual({"PAGE0", "PAGE1", "PAGE2"}, {p["code"] for p in got})

    def test_a_pca_job_gives_the_oracles_explained_variance_and_its_figures(self):
        with open(os.path.join(SMALL, "oracle_steps.json")) as f:
            oracle = json.load(f)["pca_per_participant"]
        seen = []
        job = self.lab.submit_job("pca", sessions=self.sessions, params={"groups": ["combined"]})
        self.assertIn(job.status, ("queued", "running", "succeeded"))
        result = job.wait(progress=lambda fraction, message: seen.append((fraction, message)),
                          timeout=300)
        self.assertEqual(job.status, "succeeded")
        self.assertTrue(seen, "no progress was reported")
        self.assertTrue(all(0 <= f <= 1 for f, _ in seen))
        self.assertEqual([f for f, _ in seen], sorted(f for f, _ in seen))
        by_code = {r["participant"]: r for r in result["results"]}
        for code, index in (("P01", "0"), ("P02", "1")):
            want = oracle[index]["pca"]["explained_variance_ratio"]
            got = by_code[code]["explained_variance_ratio"]
            self.assertEqual(len(got), len(want))
            for g, w in zip(got, want):
                self.assertAlmostEqual(g, w, delta=1e-6)
        self.assertTrue(job.figure("scree", "png").startswith(b"\x89PNG\r\n\x1a\n"))
        self.assertIn(b"<svg", job.figure("scree"))
        data = json.loads(job.figure("scree", "json"))
        self.assertEqual(len(data["series"]), 1)
        self.assertIsNotNone(self.lab.job(job.id).result)
        rows = job.table("explained_variance")  # its numbers as numbers, to 12 decimals
        self.assertEqual(len(rows), 2 * 45)
        for row in rows:
            want = oracle["0" if row["participant"] == "P01" else "1"]["pca"]
            self.assertIsInstance(row["component"], int)
            self.assertAlmostEqual(row["explained_variance_ratio"],
                                   want["explained_variance_ratio"][row["component"] - 1], delta=1e-11)
        with self.assertRaises(handlab.ProblemError) as caught:
            job.table("no-such-table")
        self.assertEqual(caught.exception.status, 404)

    def test_a_job_that_fails_raises_job_failed(self):
        job = self.lab.submit_job("pca", sessions=self.sessions[:1],
                                  params={"groups": ["combined"]}, time_limit_s=1e-6)
        with self.assertRaises(handlab.JobFailed) as caught:
            job.wait(timeout=300)
        self.assertIn(caught.exception.job["status"], ("failed", "cancelled"))

    def test_bad_job_parameters_are_refused_with_their_pointer(self):
        with self.assertRaises(handlab.ProblemError) as caught:
            self.lab.submit_job("pca", sessions=self.sessions, params={"by": "nobody"})
        self.assertEqual(caught.exception.status, 422)
        self.assertEqual(caught.exception.problem["pointer"], "/params/by")

    def test_a_live_session_streams_frames(self):
        participant = self.lab.create_participant("LIVE1")
        session = self.lab.create_session(participant["id"])
        stream = self.lab.live(session["id"])
        try:
            hello = next(stream)
            self.assertEqual((hello.event, hello.data["session_id"]), ("hello", session["id"]))
            frame = next(e for e in stream if e.event == "frame")
            self.assertEqual(len(frame.data["q"]), 16)
            for q in frame.data["q"]:  # the simulated hand: unit quaternions
                self.assertAlmostEqual(math.sqrt(sum(c * c for c in q)), 1.0, delta=1e-6)
        finally:
            stream.close()


class EventStreamTest(unittest.TestCase):
    """The Server-Sent Events parser on the HTML standard's own examples."""

    def parse(self, text):
        from handlab.client import _server_sent_events
        return list(_server_sent_events(iter(text.encode().splitlines(keepends=True))))

    def test_fields_comments_and_multiline_data(self):
        events = self.parse(": a comment\n\nevent: add\ndata: 73857293\n\n"
                            "data: YHOO\ndata: +2\ndata: 10\n\nid: 7\ndata:{\"a\": 1}\n\n")
        self.assertEqual(events, [handlab.Event("add", 73857293),
                                  handlab.Event("message", "YHOO\n+2\n10"),
                                  handlab.Event("message", {"a": 1}, "7")])

    def test_an_event_without_its_blank_line_is_not_dispatched(self):
        self.assertEqual(self.parse("event: end\ndata: {}\n"), [])


if __name__ == "__main__":
    unittest.main()
