"""Recognition accuracy of a policy row from its own grasps, by leave-one-out (issue 11 item 5).

The paper's two-stage k-NN (Section V-D, Fig. 15; :class:`policies.recognition.ObjectRecognizer`: geometry
from the nine estimated joint angles, eqs. (10)-(11), then stiffness within the geometry from the averaged
relative stiffness, eq. (13)) is fitted on every other grasp of the row and predicts the left-out one. A
grasp is recognised when both its geometry and its stiffness come out right. A grasp without a feature (the
hand never reached READY, or a finger never touched) is a recognition failure, as in
:mod:`experiments._blind_report`. Each row is judged on its own grasps only: the Python and firmware rows
run the same seeds bit-identically, so pooling them would put every grasp's twin in its training set.
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from policies.recognition import K, ObjectRecognizer


def leave_one_out(rows: Sequence[Dict[str, Any]]) -> Optional[Dict[str, List[bool]]]:
    """Per grasp of ``rows`` (trial summaries with ``features`` (10,) or None, ``category`` and ``material``):
    ``{"object": [...], "geometry": [...]}``, whether the leave-one-out prediction got the object (geometry
    and stiffness) and the geometry right; ``None`` when fewer than K + 1 grasps have a feature (no
    recognizer can be fitted on the others)."""
    have = [i for i, r in enumerate(rows) if r.get("features") is not None]
    if len(have) < K + 1:
        return None
    x = np.asarray([rows[i]["features"] for i in have], dtype=float)
    g = np.asarray([rows[i]["category"] for i in have], dtype=str)
    s = np.asarray([rows[i]["material"] for i in have], dtype=str)
    obj = [False] * len(rows)
    geo = [False] * len(rows)
    for j, i in enumerate(have):
        keep = np.arange(len(have)) != j
        pg, ps = ObjectRecognizer().fit(x[keep], g[keep], s[keep]).predict(x[j])
        geo[i] = bool(pg[0] == g[j])
        obj[i] = bool(geo[i] and ps[0] == s[j])
    return {"object": obj, "geometry": geo}
