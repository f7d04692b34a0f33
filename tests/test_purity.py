"""The core never imports rclpy (it must run where ROS is absent)."""
import subprocess
import sys


def test_core_imports_no_rclpy():
    code = ("import sys, swarmdelay, swarmdelay.analysis, swarmdelay.simulator, swarmdelay.cli.main, "
            "swarm_monitor.topics; import swarmdelay.cli.simulate; "
            "swarmdelay.cli.main.build_parser(); "
            "assert 'rclpy' not in sys.modules, 'rclpy imported by the core'")
    subprocess.run([sys.executable, "-c", code], check=True)
