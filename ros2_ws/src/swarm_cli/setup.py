from setuptools import find_packages, setup

package_name = "swarm_cli"
setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=[package_name, f"{package_name}.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    description="The swarm command of swarmdelay: simulate, run, monitor, replay, analyze, info, video, meanfield",
    license="Apache-2.0",
    entry_points={"console_scripts": ["swarm = swarm_cli.main:main"]},
)
