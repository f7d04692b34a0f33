from glob import glob

from setuptools import find_packages, setup

package_name = "swarmdelay"
setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=["swarmdelay", "swarmdelay.*", "swarm_ros", "swarm_ros.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        (f"share/{package_name}/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    description="Core of swarmdelay (model, simulator, analysis, swarm command)",
    license="Apache-2.0",
    entry_points={"console_scripts": ["swarm = swarmdelay.cli.main:main"]},
)
