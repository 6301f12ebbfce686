from glob import glob

from setuptools import find_packages, setup

package_name = "bruce_description"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["mjcf/*.xml", "data/*.csv"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/mjcf", glob(package_name + "/mjcf/*.xml")),
        ("share/" + package_name + "/urdf", glob("urdf/*.urdf")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="BRUCE walking stack developers",
    description="BRUCE robot model shared by every node",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "bruce-generate-mjcf = bruce_description.generate:main",
        ],
    },
)
