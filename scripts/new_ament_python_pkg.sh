#!/usr/bin/env bash
# Usage: scripts/new_ament_python_pkg.sh NAME "description" "dep1 dep2 ..."
# Writes the ament_python boilerplate (package.xml, setup.cfg, resource marker).
set -euo pipefail
name=$1; desc=$2; deps=${3:-}
mkdir -p "$name/$name" "$name/resource"
touch "$name/resource/$name"
[ -f "$name/$name/__init__.py" ] || echo "\"\"\"$desc\"\"\"" > "$name/$name/__init__.py"
{
  echo '<?xml version="1.0"?>'
  echo '<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>'
  echo '<package format="3">'
  echo "  <name>$name</name>"
  echo '  <version>0.1.0</version>'
  echo "  <description>$desc</description>"
  echo '  <maintainer email="dev@bruce-walking.invalid">BRUCE walking stack developers</maintainer>'
  echo '  <license>Apache-2.0</license>'
  for d in $deps; do echo "  <exec_depend>$d</exec_depend>"; done
  echo '  <test_depend>python3-pytest</test_depend>'
  echo '  <export>'
  echo '    <build_type>ament_python</build_type>'
  echo '  </export>'
  echo '</package>'
} > "$name/package.xml"
cat > "$name/setup.cfg" <<CFG
[develop]
script_dir=\$base/lib/$name
[install]
install_scripts=\$base/lib/$name
CFG
