from setuptools import find_packages, setup

package_name = "swarm_ros"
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
    description="ROS glue shared by the swarmdelay nodes: wire format, QoS, parameters, layout, launcher, domain leases, shared-memory cleanup",
    license="Apache-2.0",
)
