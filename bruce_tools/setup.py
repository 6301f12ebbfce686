from setuptools import find_packages, setup

package_name = "bruce_tools"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="BRUCE walking stack developers",
    description="Operator tools: MCAP recorder and player, teleop, live status, topic monitor.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "bruce-record = bruce_tools.recorder:record_main",
            "bruce-play = bruce_tools.recorder:play_main",
            "bruce-teleop = bruce_tools.teleop:main",
            "bruce-status = bruce_tools.status:main",
        ],
    },
)
