"""The HandLab REST API (``/api/v1``) from Python, with the standard library only.

Every refusal of the server raises :class:`ProblemError`, which carries the HTTP status and the
server's problem document (RFC 9457: ``detail``, and ``pointer``, ``line`` or ``field`` naming
the place at fault). Series come as numpy arrays when numpy is installed (missing samples as
NaN), else as lists (missing samples as ``None``).
"""

from __future__ import annotations

import csv
import http.client
import io
import json
import os
import re
import time
import urllib.error
import urllib.parse
import urllib.request
from dataclasses import dataclass
from typing import Any, Callable, Dict, Iterator, List, Mapping, Optional, Sequence, Union

try:
    import numpy as _np
except ImportError:  # the client works without it
    _np = None

Json = Any
PathLike = Union[str, "os.PathLike[str]"]

__all__ = ["Client", "Event", "HandLabError", "Job", "JobFailed", "ProblemError"]


class HandLabError(Exception):
    """Anything HandLab refused or could not do, or a server that could not be reached."""


class ProblemError(HandLabError):
    """The server answered with an error: ``status`` (e.g. 404) and ``problem`` (its document)."""

    def __init__(self, method: str, path: str, status: int, problem: Dict[str, Any]):
        self.method = method
        self.path = path
        self.status = status
        self.problem = problem
        where = next((f"{k} {problem[k]}" for k in ("pointer", "line", "field") if k in problem), "")
        text = f"{method} {path}: {status} {problem.get('title', '')}: {problem.get('detail', '')}"
        super().__init__(text + (f" (at {where})" if where else ""))


class JobFailed(HandLabError):
    """A job ended without a result (failed or cancelled); ``job`` is its last document."""

    def __init__(self, job: Dict[str, Any]):
        self.job = job
        super().__init__(f"job {job['id']} ({job['type']}) {job['status']}: {job.get('error') or ''}")


@dataclass(frozen=True)
class Event:
    """One Server-Sent Event: its type (``frame``, ``trial``, ``progress``, …) and JSON data."""

    event: str
    data: Json
    id: Optional[str] = None


class Client:
    """A connection to one HandLab server.

    >>> lab = Client("http://127.0.0.1:8080", token)
    >>> [p["code"] for p in lab.participants()]

    ``numpy``: ``None`` gives arrays when numpy is installed, ``False`` always lists.
    ``timeout``: seconds to wait for each answer to start (and between events of a stream).
    """

    def __init__(self, url: str, token: Optional[str] = None, *, timeout: float = 60.0,
                 numpy: Optional[bool] = None):
        self.url = url.rstrip("/")
        self.token = token
        self.timeout = timeout
        if numpy and _np is None:
            raise HandLabError("numpy=True, but numpy is not installed")
        self._np = _np if numpy is not False else None

    # -- requests ---------------------------------------------------------------------------

    def request(self, method: str, path: str, *, query: Optional[Mapping[str, Any]] = None,
                json_body: Json = None, body: Any = None, headers: Optional[Mapping[str, str]] = None,
                timeout: Optional[float] = None):
        """Sends one request and returns the open ``http.client.HTTPResponse`` (a context manager).

        ``path`` is under the server (``/api/v1/...``); ``query`` values of ``None`` are left out,
        booleans are sent as ``true``/``false``. Raises :class:`ProblemError` for any 4xx or 5xx,
        :class:`HandLabError` when no answer comes (no server there, a time-out).
        """
        all_headers = {"Accept": "application/json"}
        if self.token:
            all_headers["Authorization"] = f"Bearer {self.token}"
        if json_body is not None:
            body = json.dumps(json_body).encode()
            all_headers["Content-Type"] = "application/json"
        all_headers.update(headers or {})
        url = self.url + path + _query_string(query)
        req = urllib.request.Request(url, data=body, method=method, headers=all_headers)
        try:
            return urllib.request.urlopen(req, timeout=timeout or self.timeout)
        except urllib.error.HTTPError as e:
            with e:
                raise ProblemError(method, path, e.code, _problem(e)) from None
        except (urllib.error.URLError, OSError) as e:
            reason = getattr(e, "reason", e)
            raise HandLabError(f"{method} {path}: no answer from {self.url} ({reason})") from e

    def get(self, path: str, **query: Any) -> Json:
        """``GET path`` and its JSON answer."""
        with self.request("GET", path, query=query) as r:
            return json.load(r)

    def post(self, path: str, body: Json = None, **query: Any) -> Json:
        """``POST path`` with a JSON body (or none) and its JSON answer."""
        with self.request("POST", path, query=query, json_body=body) as r:
            return json.load(r)

    def all(self, path: str, **query: Any) -> List[Json]:
        """Every item of a list route, page after page (``?after``, ``next_after``)."""
        items: List[Json] = []
        after = None
        while True:
            page = self.get(path, after=after, **query)
            items += page["items"]
            after = page["next_after"]
            if after is None:
                return items

    # -- study records ----------------------------------------------------------------------

    def version(self) -> Dict[str, Any]:
        """The server's version and build (no token needed)."""
        return self.get("/api/v1/version")

    def participants(self) -> List[Dict[str, Any]]:
        """Every participant (``id``, ``code``, ``handedness``, hand sizes, …)."""
        return self.all("/api/v1/participants")

    def create_participant(self, code: str, **fields: Any) -> Dict[str, Any]:
        """Creates a participant (``handedness``, ``age_range``, ``sex``, ``hand_length_cm``, …)."""
        return self.post("/api/v1/participants", {"code": code, **fields})

    def protocols(self) -> List[Dict[str, Any]]:
        """Every version of every protocol."""
        return self.all("/api/v1/protocols")

    def sessions(self, participant: Optional[int] = None) -> List[Dict[str, Any]]:
        """Every session, or a participant's (by participant id)."""
        return self.all("/api/v1/sessions", participant=participant)

    def create_session(self, participant_id: int, **fields: Any) -> Dict[str, Any]:
        """Creates a session (``protocol_id``, ``tracker``, ``operator``, ``hand``, ``notes``)."""
        return self.post("/api/v1/sessions", {"participant_id": participant_id, **fields})

    def trials(self, session: Optional[int] = None, participant: Optional[int] = None,
               movement: Optional[str] = None, status: Optional[str] = None) -> List[Dict[str, Any]]:
        """Trials, filtered by session id, participant id, movement id or status (e.g. ``done``)."""
        return self.all("/api/v1/trials", session=session, participant=participant,
                        movement=movement, status=status)

    def trial(self, trial_id: int) -> Dict[str, Any]:
        """One trial with its acquisition record (rates, drops, clock offset, …)."""
        return self.get(f"/api/v1/trials/{trial_id}")

    def mark(self, trial_id: int, label: str,
             trial_time_s: Optional[float] = None) -> Dict[str, Any]:
        """Marks an event in a trial: now, in the trial being recorded, or at ``trial_time_s``
        (seconds from its first frame) of a recorded one. Exported as BIDS events."""
        body: Dict[str, Any] = {"label": label}
        if trial_time_s is not None:
            body["trial_time_s"] = trial_time_s
        return self.post(f"/api/v1/trials/{trial_id}/events", body)

    def trial_events(self, trial_id: int) -> List[Dict[str, Any]]:
        """A trial's event marks, by trial time (``label``, ``trial_time_s``, ``host_time_ms``)."""
        return self.get(f"/api/v1/trials/{trial_id}/events")["items"]

    # -- samples and joint angles -----------------------------------------------------------

    def samples(self, trial_id: int, boresighted: bool = False) -> Dict[str, Any]:
        """A trial's raw samples: ``t`` (s), ``frame_counter`` and ``quaternions`` (frame ×
        16 stations × w,x,y,z); ``boresighted=True`` applies the session's boresight."""
        s = self.get(f"/api/v1/trials/{trial_id}/samples", boresighted=boresighted or None)
        if self._np is not None:
            np = self._np
            s["t"] = np.array(s["t"], dtype=float)
            s["frame_counter"] = np.array(s["frame_counter"], dtype=np.int64)
            q = [[st if st is not None else [None] * 4 for st in f] for f in s["quaternions"]]
            s["quaternions"] = np.array(q, dtype=float).reshape(-1, 16, 4)
        return s

    def joints(self, session_id: int, filter_hz: Optional[float] = 5.0) -> List[Dict[str, Any]]:
        """The joint angles of a session's accepted trials, one dict per trial: ``movement``,
        ``repetition``, ``t`` (s) and ``dof_deg`` (SPEC §1's DoF names → degrees), low-pass
        filtered at ``filter_hz`` (``None``: unfiltered)."""
        trials = self.get(f"/api/v1/sessions/{session_id}/joints", filter_hz=filter_hz)["trials"]
        if self._np is not None:
            np = self._np
            for t in trials:
                t["t"] = np.array(t["t"], dtype=float)
                t["dof_deg"] = {k: np.array(v, dtype=float) for k, v in t["dof_deg"].items()}
        return trials

    # -- files in and out -------------------------------------------------------------------

    def import_recording(self, path: PathLike, *, participant: Optional[str] = None,
                         protocol: Optional[str] = None, rate: Optional[float] = None,
                         movement: Optional[str] = None, repetition: Optional[int] = None,
                         stream: Optional[str] = None,
                         channel_order: Optional[str] = None) -> List[int]:
        """Imports a recording file and returns the ids of the sessions it made.

        A long or wide CSV (SPEC §8), the same gzipped (``.gz``), or an XDF file (``.xdf``).
        Atomic: a file with one bad line imports nothing, and the :class:`ProblemError` names
        the line and field (the byte and chunk of an XDF file). For XDF only: ``participant``
        (a code; default the tracker stream's ``desc/subject/id``), ``movement`` and
        ``repetition`` (the whole file is one trial; default: the file's trial markers),
        ``stream`` (the tracker stream's name) and ``channel_order`` (``labels`` or
        ``station-major``).
        """
        name = os.fspath(path)
        headers = {"Content-Type": "text/csv", "Content-Length": str(os.path.getsize(name))}
        if name.endswith(".gz"):
            headers["Content-Encoding"] = "gzip"
        elif name.endswith(".xdf"):
            headers["Content-Type"] = "application/x-xdf"
        query = {"name": os.path.basename(name), "participant": participant,
                 "protocol": protocol, "rate": rate, "movement": movement,
                 "repetition": repetition, "stream": stream, "channel_order": channel_order}
        with open(name, "rb") as f, self.request("POST", "/api/v1/imports", query=query, body=f,
                                                 headers=headers) as r:
            return json.load(r)["session_ids"]

    def export(self, out: PathLike, *, session: Optional[int] = None,
               participant: Optional[str] = None, format: str = "long") -> None:
        """Writes the accepted trials of a session or participant (code) to ``out``: ``long``
        or ``wide`` CSV, or ``bids`` (a tar of a Motion-BIDS tree)."""
        query = {"session": session, "participant": participant, "format": format}
        with self.request("GET", "/api/v1/exports", query=query) as r, open(out, "wb") as f:
            while chunk := r.read(1 << 16):
                f.write(chunk)

    # -- analysis jobs ----------------------------------------------------------------------

    def submit_job(self, type: str, sessions: Optional[Sequence[int]] = None,
                   participants: Optional[Sequence[str]] = None,
                   params: Optional[Mapping[str, Any]] = None,
                   time_limit_s: Optional[float] = None) -> "Job":
        """Queues an analysis job (``pca``, ``joint-angles``, ``joint-ranking``, …) over the
        accepted trials of the given sessions (ids) and participants (codes)."""
        body: Dict[str, Any] = {"type": type, "params": dict(params or {})}
        if sessions is not None:
            body["sessions"] = list(sessions)
        if participants is not None:
            body["participants"] = list(participants)
        if time_limit_s is not None:
            body["time_limit_s"] = time_limit_s
        return Job(self, self.post("/api/v1/jobs", body))

    def job(self, job_id: int) -> "Job":
        """A job already submitted."""
        return Job(self, self.get(f"/api/v1/jobs/{job_id}"))

    def job_types(self) -> List[Dict[str, Any]]:
        """The job types and their parameter schemas."""
        return self.get("/api/v1/job-types")["items"]

    # -- streams ----------------------------------------------------------------------------

    def events(self, path: str, timeout: Optional[float] = None, **query: Any) -> Iterator[Event]:
        """The Server-Sent Events of ``path``, as they come; ends when the server ends it.
        ``timeout``: seconds to wait for each line (the server sends a keep-alive now and then)."""
        headers = {"Accept": "text/event-stream"}
        with self.request("GET", path, query=query, headers=headers, timeout=timeout) as r:
            yield from _server_sent_events(r)

    def live(self, session_id: int) -> Iterator[Event]:
        """A session's live stream: ``hello``, then ``frame`` (quaternions, and ``dof_deg`` once
        boresighted), ``health``, ``trial``, ``event`` (a mark), ``cue``, ``run``, ``boresight``,
        ``tracker`` and ``lagged`` events. An experimenter's token connects the session's
        tracker."""
        return self.events(f"/api/v1/sessions/{session_id}/live")


class Job:
    """An analysis job on the server: ``id``, ``status`` and its last fetched ``document``."""

    def __init__(self, client: Client, document: Dict[str, Any]):
        self.client = client
        self.document = document
        self.id: int = document["id"]

    def __repr__(self) -> str:
        return f"<handlab.Job {self.id} {self.document['type']} {self.status}>"

    @property
    def status(self) -> str:
        """``queued``, ``running``, ``succeeded``, ``failed`` or ``cancelled`` (when last fetched)."""
        return self.document["status"]

    def refresh(self) -> Dict[str, Any]:
        """Fetches the job's document again (status, progress, result once it succeeded)."""
        self.document = self.client.get(f"/api/v1/jobs/{self.id}")
        return self.document

    def wait(self, progress: Optional[Callable[[float, str], None]] = None,
             timeout: Optional[float] = None) -> Dict[str, Any]:
        """Waits for the job to end and returns its result document.

        ``progress(fraction, message)`` is called as the job reports progress. Raises
        :class:`JobFailed` when it fails or is cancelled, ``TimeoutError`` after ``timeout`` s.
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.refresh()["status"] in ("queued", "running"):
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and left <= 0:
                raise TimeoutError(f"job {self.id} still {self.status} after {timeout} s")
            try:  # each line within what is left (keep-alives come every few seconds)
                wait = self.client.timeout if left is None else min(left, self.client.timeout)
                for e in self.client.events(f"/api/v1/jobs/{self.id}/events", timeout=wait):
                    if progress and e.event == "progress":
                        progress(e.data["progress"], e.data["message"])
                    if e.event == "end" or (deadline is not None and time.monotonic() > deadline):
                        break
            except (HandLabError, OSError, http.client.HTTPException):
                time.sleep(min(1.0, max(0.0, left or 1.0)))  # cut off or timed out: ask again
        if self.status != "succeeded":
            raise JobFailed(self.document)
        return self.document["result"]

    @property
    def result(self) -> Optional[Dict[str, Any]]:
        """The result document once the job succeeded (as last fetched), else ``None``."""
        return self.document.get("result")

    def figure(self, name: str, fmt: str = "svg", path: Optional[PathLike] = None) -> bytes:
        """A figure of the job as ``svg``, ``png``, ``pdf`` or ``json`` (the data it was drawn
        from); written to ``path`` too when given."""
        with self.client.request("GET", f"/api/v1/jobs/{self.id}/figures/{name}.{fmt}") as r:
            content = r.read()
        if path is not None:
            with open(path, "wb") as f:
                f.write(content)
        return content

    def table(self, name: str) -> List[Dict[str, Any]]:
        """A table of the job, one dict per row; a column whose every value is a number holds
        ints or floats (not one with a leading zero, such as a code "007")."""
        with self.client.request("GET", f"/api/v1/jobs/{self.id}/tables/{name}.csv") as r:
            rows = list(csv.DictReader(io.TextIOWrapper(r, encoding="utf-8", newline="")))
        for column in rows[0].keys() if rows else ():
            if any(_CODE.match(row[column]) for row in rows):
                continue
            for kind in (int, float):
                try:
                    values = [kind(row[column]) for row in rows]
                except ValueError:
                    continue
                for row, value in zip(rows, values):
                    row[column] = value
                break
        return rows

    def cancel(self) -> Dict[str, Any]:
        """Stops the job if it is queued or running (a ProblemError 409 once it has ended)."""
        self.document = self.client.post(f"/api/v1/jobs/{self.id}/cancel")
        return self.document


_CODE = re.compile(r"-?0[0-9]")  # "007": a code, not the number 7


def _query_string(query: Optional[Mapping[str, Any]]) -> str:
    if not query:
        return ""
    pairs = [(k, ("true" if v else "false") if isinstance(v, bool) else v)
             for k, v in query.items() if v is not None]
    return "?" + urllib.parse.urlencode(pairs) if pairs else ""


def _problem(e: urllib.error.HTTPError) -> Dict[str, Any]:
    """The problem document of an error answer, or one made of its status and text."""
    text = e.read().decode("utf-8", "replace")
    try:
        doc = json.loads(text)
        if isinstance(doc, dict) and "detail" in doc:
            return doc
    except ValueError:
        pass
    return {"title": e.reason, "status": e.code, "detail": text.strip()[:2000]}


def _server_sent_events(lines: Iterator[bytes]) -> Iterator[Event]:
    """Parses an event stream (the HTML standard's rules: ``event``, ``data`` lines joined by
    newlines, ``id``; comments and unknown fields ignored; a blank line dispatches)."""
    event, data, last_id = "", [], None
    for raw in lines:
        line = raw.decode("utf-8").rstrip("\r\n")
        if not line:
            if data:
                text = "\n".join(data)
                try:
                    value = json.loads(text)
                except ValueError:
                    value = text
                yield Event(event or "message", value, last_id)
            event, data = "", []
            continue
        if line.startswith(":"):
            continue
        field, _, value = line.partition(":")
        value = value[1:] if value.startswith(" ") else value
        if field == "event":
            event = value
        elif field == "data":
            data.append(value)
        elif field == "id":
            last_id = value
