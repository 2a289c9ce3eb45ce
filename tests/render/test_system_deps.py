"""scripts/install-system-deps.sh: reports, and installs only what is missing (apt stubbed)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "install-system-deps.sh"


def run(args, path_prefix=None):
    env = dict(os.environ)
    if path_prefix is not None:
        env["PATH"] = f"{path_prefix}:{env['PATH']}"
    return subprocess.run(["bash", str(SCRIPT), *args], capture_output=True, text=True, env=env,
                          timeout=60)


def stub(folder: Path, name: str, body: str) -> None:
    p = folder / name
    p.write_text("#!/bin/bash\n" + body)
    p.chmod(0o755)


def test_this_machine_has_the_renderer_libraries():
    r = run(["--check"])
    assert r.returncode == 0, r.stdout + r.stderr
    assert "present" in r.stdout


def test_installs_only_the_missing_packages(tmp_path):
    log = tmp_path / "apt.log"
    stub(tmp_path, "dpkg-query",
         'pkg="${@: -1}"; [[ "$pkg" == libgl1-mesa-dri ]] && exit 1; '
         "printf 'install ok installed'\n")
    stub(tmp_path, "apt-get", f'echo "$*" >> {log}\n')
    stub(tmp_path, "id", "echo 0\n")  # as root
    r = run([], tmp_path)
    assert r.returncode == 0, r.stderr
    assert "installing libgl1-mesa-dri" in r.stdout
    calls = log.read_text().splitlines()
    assert calls[-1].endswith("install -y -qq --no-install-recommends libgl1-mesa-dri")
    # not root: prints the command instead of running apt-get
    stub(tmp_path, "id", "echo 1000\n")
    log.write_text("")
    r = run([], tmp_path)
    assert r.returncode == 1
    assert "sudo apt-get install -y libgl1-mesa-dri" in r.stderr
    assert log.read_text() == ""
