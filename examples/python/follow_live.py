"""Follow a session live: print each trial as it starts and ends, and the first joint angles of
each second of frames (once the session is boresighted), until interrupted.

    PYTHONPATH=DIR python3 examples/python/follow_live.py URL TOKEN SESSION_ID

An analyst's token only listens; an experimenter's also connects the session's tracker.
"""

import sys

import handlab


def main(url, token, session_id):
    lab = handlab.Client(url, token)
    last_second = None
    for e in lab.live(int(session_id)):
        if e.event == "hello":
            print(f"session {e.data['session_id']} on tracker '{e.data['tracker'] or 'simulated'}'")
        elif e.event == "trial":
            d = e.data
            print(f"trial {d.get('trial_id')} ({d['movement']} #{d['repetition']}): {d['status']}")
        elif e.event == "frame" and int(e.data["t"]) != last_second:
            last_second = int(e.data["t"])
            joints = e.data.get("dof_deg")
            shown = (f"I_MCP flexion {joints['I_MCP_flexion']:6.1f}°" if joints
                     else "not boresighted: no joint angles")
            print(f"t={e.data['t']:7.2f} s  {shown}")
        elif e.event in ("tracker", "lagged"):
            print(f"{e.event}: {e.data}")


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    try:
        main(*sys.argv[1:])
    except KeyboardInterrupt:
        pass
