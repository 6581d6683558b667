"""Finding the project's executables as `ros2 run` does, and the aliases of moved ones.

``analyze`` moved to the tol_analysis package (it reads bags and needs neither rclpy nor
pybullet); ``ros2 run tol_evolution analyze`` keeps working through the alias here, which runs
``tol_analysis``'s executable with the same arguments. tol_evolution does not import
tol_analysis (the analysis depends on the evolution's bag reader, not the other way round).
"""

from __future__ import annotations

import os
import sys

from ament_index_python.packages import PackageNotFoundError, get_package_prefix

from tol_evolution.cli.terminal import command


def executable(pkg: str, exe: str) -> str:
    """The path of ``exe`` of package ``pkg`` through the ament index; SystemExit naming the
    package when it is not installed or not sourced."""
    try:
        path = os.path.join(get_package_prefix(pkg), "lib", pkg, exe)
    except PackageNotFoundError:
        raise SystemExit(f"{exe}: package {pkg} is not installed (build the workspace with "
                         f"colcon and source its install/setup.bash)") from None
    if not os.access(path, os.X_OK):
        raise SystemExit(f"{exe}: {path} is missing; rebuild package {pkg}")
    return path


@command
def analyze() -> None:
    """`ros2 run tol_evolution analyze ...` = `ros2 run tol_analysis analyze ...`."""
    exe = executable("tol_analysis", "analyze")
    os.execv(exe, [exe, *sys.argv[1:]])
