"""Run the explorer's engine (``imuvib/explorer/engine.js``) under node: the one runner of the explorer's tests."""

import json
import shutil
import subprocess

from imuvib import explorer as X

__all__ = ["NODE", "run_js"]

#: The node executable, None when node is not installed (the tests that need it are then skipped).
NODE = shutil.which("node")

RUNNER = """
const calls = JSON.parse(require("fs").readFileSync(0, "utf8"));
const out = calls.map(([fn, args]) => {
  if (fn === "readout") {                        // readout of a state: evaluate, then format
    const [spec, state] = args;
    return IMUVIB_EXPLORER.readout(spec, state, IMUVIB_EXPLORER.evaluate(spec, state));
  }
  return IMUVIB_EXPLORER[fn](...args);
});
process.stdout.write(JSON.stringify(out));
"""


def run_js(*calls):
    """Run ``IMUVIB_EXPLORER[fn](*args)`` for each ``(fn, args)`` under node; the results in order (NaN → None).

    ``("readout", (spec, state))`` evaluates the state first and gives the engine's readout of it.
    """
    proc = subprocess.run([NODE, "-e", X.ENGINE_JS + RUNNER], input=json.dumps(calls), capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout)
