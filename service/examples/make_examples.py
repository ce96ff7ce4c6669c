"""Write the Swagger examples from a real ETH scene (run once; the JSON files are committed).

Run: SFMGNET_DATA=../shared/datasets/opentraj .venv/bin/python service/examples/make_examples.py
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from sfmgnet.data import load_scene
from sfmgnet.evaluate.windows import OBSERVED_STEPS, scene_windows

HERE = Path(__file__).parent
FRAMES = (4630, 4880)  # the paper's case study (pedestrians 84-91)


def main() -> None:
    root = Path(os.environ.get("SFMGNET_DATA", "../shared/datasets/opentraj"))
    windows = scene_windows(load_scene(root, "eth"))
    inside = (windows.start_frame >= FRAMES[0]) & (windows.start_frame <= FRAMES[1])
    counts = np.where(inside, windows.agent_mask.sum(axis=1), -1)
    entry = int(np.argmax(counts))  # the busiest scene of the case study
    agents, groups = [], {}
    for a in np.flatnonzero(windows.agent_mask[entry]):
        known = np.flatnonzero(windows.history_mask[entry, a])
        history = [[round(float(k * windows.step_s), 2), *np.round(windows.history[
            entry, a, k], 3).tolist()] for k in known]
        agent_id = str(int(windows.agent_id[entry, a]))
        agents.append({"id": agent_id, "history": history})
        if windows.group_id[entry, a] >= 0:
            groups.setdefault(int(windows.group_id[entry, a]), []).append(agent_id)
    segments = windows.segments[entry][windows.segment_mask[entry]]
    obstacles = {"segments": np.round(segments, 3).tolist()[:12], "circles": []}
    now = round(float((OBSERVED_STEPS - 1) * windows.step_s), 2)
    predict = {"timestamp": now, "agents": agents,
               "groups": [g for g in groups.values() if len(g) > 1],
               "obstacles": obstacles, "horizon_steps": 12, "frame_id": "eth_world"}
    (HERE / "eth_predict.json").write_text(json.dumps(predict) + "\n")
    snapshot = {"timestamp": now,
                "agents": [{"id": a["id"], "position": a["history"][-1][1:]} for a in agents],
                "groups": predict["groups"], "obstacles": obstacles, "horizon_steps": 12,
                "frame_id": "eth_world"}
    (HERE / "eth_snapshot.json").write_text(json.dumps(snapshot) + "\n")
    print(f"eth start frame {int(windows.start_frame[entry])}: {len(agents)} agents, "
          f"{len(predict['groups'])} groups, {len(obstacles['segments'])} segments")


if __name__ == "__main__":
    main()
