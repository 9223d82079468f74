"""The standalone monitor sits below the agent layer: `swarmctl monitor` (its CLI, the
bus observer, the service, the shared core) loads nothing of `swarmctl.agent` nor the
simulator (`sitl_bridge`), also when it computes its limits from a config and looks
for operator obstacles: it observes deployments whose agents run elsewhere."""
import json
import subprocess
import sys
from pathlib import Path


def test_the_standalone_monitor_imports_no_agent_nor_simulator_module():
    code = ("import sys, json; import swarmctl.cli.monitor, swarmctl.monitor.service, "
            "swarmctl.monitor.observer, swarmctl.monitor; from swarmctl import config; "
            "cfg = config.load('configs/paper-6dof.yaml'); "
            "swarmctl.monitor.limits_from_config(cfg); "
            "swarmctl.monitor.operator_obstacle_samples([], 0.0); "
            "swarmctl.monitor.service.ObservedRecorder(cfg, 0.1); "
            "print(json.dumps(sorted(m for m in sys.modules "
            "if m.startswith(('swarmctl.agent', 'sitl_bridge')))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         cwd=Path(__file__).resolve().parents[2])
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout) == []
