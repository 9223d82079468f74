"""The endpoint files a `swarmctl run` leaves so that operator commands find it: a
pointer per run under ``$TMPDIR/swarmctl-$UID/`` and ``OUT/zenoh.json`` (read back by
``swarmctl.cli.discovery``)."""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path


def runtime_dir() -> Path:
    return Path(tempfile.gettempdir()) / f"swarmctl-{os.getuid()}"


def write_endpoint_files(swarm: str, endpoint: str, out_dir: Path | None,
                         vehicles: tuple[int, ...] = (),
                         security: dict | None = None) -> tuple[Path | None, Path | None]:
    """A per-run pointer ``$TMPDIR/swarmctl-$UID/<swarm>.<pid>.<port>.json`` and
    ``OUT/zenoh.json`` (with the run's vehicle ids, which operator commands wait for, and
    for a secured run what its CA and roster are: security.admission.run_security_info);
    returns (pointer, out file), None for what could not be written."""
    port = endpoint.rsplit(":", 1)[-1]
    doc = json.dumps({"swarm": swarm, "connect": [endpoint], "pid": os.getpid(),
                      "out_dir": str(out_dir) if out_dir else None,
                      "vehicles": [int(v) for v in vehicles],
                      **({"security": security} if security else {})}) + "\n"
    written = []
    for p in (runtime_dir() / f"{swarm}.{os.getpid()}.{port}.json",
              Path(out_dir) / "zenoh.json" if out_dir else None):
        try:
            if p is None:
                raise OSError
            p.parent.mkdir(parents=True, exist_ok=True)
            tmp = p.with_suffix(".tmp")
            tmp.write_text(doc)
            tmp.replace(p)
            written.append(p)
        except OSError:
            written.append(None)
    return written[0], written[1]
