<?xml version="1.0"?>
<!--
  Package manifest for the drake_energy_ctrl iiwa model folder, so that
  pydrake's PackageMap can register it by name
  (parser.package_map().PopulateFromFolder(model_directory())) and a scenario
  may refer to package://drake_energy_ctrl_models/iiwa7_r800.sdf.  The SDF
  itself uses no package:// URIs.
-->
<package format="2">
  <name>drake_energy_ctrl_models</name>
  <version>0.1.0</version>
  <description>
    Mesh-free SDFormat model of the KUKA LBR iiwa 7 R800 (Drake iiwa7
    kinematics and inertials, iiwa 7 limits, rotor inertia, cylinder
    collision/visual primitives, flange frame iiwa_link_ee_kuka).
  </description>
  <maintainer email="noreply@example.com">drake_energy_ctrl</maintainer>
  <license>BSD-3-Clause</license>
</package>
