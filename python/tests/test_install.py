"""`cmake --install` puts a working cow package where Debian's python3 looks."""

import os
import subprocess
import sys

from conftest import BUILD


def test_the_installed_package_imports_and_steps(robothor_dataset, tmp_path):
    episodes, houses = robothor_dataset
    subprocess.run(["cmake", "--install", str(BUILD), "--prefix", str(tmp_path)], check=True,
                   capture_output=True)
    version = f"python{sys.version_info.major}.{sys.version_info.minor}"
    site = tmp_path / "lib" / version / "dist-packages"
    assert (site / "cow" / "__init__.py").is_file()
    code = ("import cow, numpy as np; "
            f"e = cow.VectorEnv('robothor-like', num_envs=2, width=16, height=16, policy='none', "
            f"episodes={episodes!r}, houses={houses!r}); "
            "o, _ = e.reset(); r = e.step(np.array([1, 2])); "
            "print(cow.__file__, o['rgb'].shape, r[1].shape)")
    env = dict(os.environ, PYTHONPATH=str(site))
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            env=env, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    path, *shapes = result.stdout.split()
    assert path.startswith(str(site))
    assert " ".join(shapes) == "(2, 16, 16, 3) (2,)"
