"""The arm in Meshcat: the simulated plant's own geometry, or a visualisation plant fed by measured joints.

A simulated station has a SceneGraph, and ``MeshcatVisualizer`` draws its
``query_object``.  A station for a real robot (``!Fri``, ``!Lcm``) has none, so
``add_robot_view`` adds, as Drake's ``HardwareStation`` does with
``hardware=True``, a second MultibodyPlant of the same iiwa model with its own
SceneGraph that is never simulated: ``MultibodyPositionToGeometryPose`` turns
the station's ``position_measured`` into geometry poses, and the visualiser
draws those.  The same function with a constant position source draws the arm
at a fixed posture (``drake-energy-ctrl view``).
"""

from __future__ import annotations

from dataclasses import dataclass

from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, SceneGraph
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.rendering import MultibodyPositionToGeometryPose

from drake_energy_ctrl.robot.model import add_iiwa

ROBOT_PREFIX = "robot"
ROBOT_ALPHA = 0.55


@dataclass
class RobotView:
    """What ``add_robot_view`` added: the visualiser and, on hardware, the visualisation plant."""

    visualizer: object
    plant: MultibodyPlant | None = None  # the visualisation plant (None: the station's own geometry)
    scene_graph: SceneGraph | None = None


def add_visualization_plant(
    builder, position_output, meshcat, *, tool=None, publish_period: float | None = None
) -> RobotView:
    """Draw the iiwa (with ``tool``, a ``config.tool.ToolConfig``, on its flange) at the joint positions on
    ``position_output`` (7, rad), with a plant that is never simulated."""
    scene_graph = builder.AddNamedSystem("viz_scene_graph", SceneGraph())
    plant = MultibodyPlant(time_step=0.0)
    plant.set_name("viz_plant")
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    add_iiwa(plant, tool=tool)
    plant.Finalize()
    # The plant itself is not added to the diagram: only its geometry poses are needed.
    to_pose = builder.AddNamedSystem("viz_positions_to_poses", MultibodyPositionToGeometryPose(plant))
    builder.Connect(position_output, to_pose.get_input_port())
    builder.Connect(to_pose.get_output_port(), scene_graph.get_source_pose_port(plant.get_source_id()))
    _free_alpha_slider(meshcat)
    visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, _params(publish_period))
    return RobotView(visualizer, plant, scene_graph)


def add_robot_view(builder, station, meshcat, *, tool=None, publish_period: float | None = None) -> RobotView:
    """The arm in Meshcat from any station: its SceneGraph when it has one (the simulated tool is in it),
    else its measured positions (and ``tool`` drawn on the flange)."""
    if station.HasOutputPort("query_object"):
        _free_alpha_slider(meshcat)
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, station.GetOutputPort("query_object"), meshcat, _params(publish_period)
        )
        return RobotView(visualizer)
    return add_visualization_plant(
        builder, station.GetOutputPort("position_measured"), meshcat, tool=tool, publish_period=publish_period
    )


def _free_alpha_slider(meshcat) -> None:
    """A Meshcat reused for a new run still has the last run's opacity slider: the visualiser adds its own."""
    name = f"{ROBOT_PREFIX} α"
    if name in meshcat.GetSliderNames():
        meshcat.DeleteSlider(name)


def _params(publish_period: float | None) -> MeshcatVisualizerParams:
    params = MeshcatVisualizerParams()
    params.prefix = ROBOT_PREFIX
    # Half see-through, so that the constrained points inside the links show; a slider ("robot α") changes it.
    params.enable_alpha_slider = True
    params.initial_alpha_slider_value = ROBOT_ALPHA
    if publish_period is not None:
        params.publish_period = publish_period
    return params
