from glob import glob

from setuptools import find_packages, setup

package_name = "swarmdelay"
setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=["swarmdelay", "swarmdelay.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        (f"share/{package_name}/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    description="Core of swarmdelay (model, simulator, analysis, mean field, recording formats; no rclpy)",
    license="Apache-2.0",
)
