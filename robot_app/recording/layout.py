"""The Foxglove layout shipped as ``config/foxglove-layout.json``: the 3D view (map, scan,
pose, route, executed path, in the map frame), the camera and the foam overlay, the foam
force plot, the machine's states over time, the event log and the latest tags. Built
with the SDK's typed layout classes, so it stays a layout Foxglove reads."""

from __future__ import annotations

import json

import foxglove.layouts as fl

from robot_app.recording.channels import TOPICS


def layout() -> fl.Layout:
    three_d = fl.ThreeDeePanel(title="map, scan, pose and route", config=fl.ThreeDeeConfig(
        follow_tf="base_link", follow_mode="follow-position",
        topics={TOPICS[n]: fl.BaseRendererGridTopicSettings(visible=True)
                if n == "map" else fl.BaseRendererLaserScanTopicSettings(visible=True)
                if n == "scan" else fl.BaseRendererPoseTopicSettings(visible=True)
                if n == "pose" else fl.BaseRendererSceneUpdateTopicSettings(visible=True)
                for n in ("map", "scan", "pose", "route", "path")}))
    camera = fl.ImagePanel(title="camera", config=fl.ImageConfig(
        image_mode=fl.ImageModeConfig(image_topic=TOPICS["camera"])))
    foam = fl.ImagePanel(title="foam overlay: snakes, contacts, forces", config=fl.ImageConfig(
        image_mode=fl.ImageModeConfig(image_topic=TOPICS["overlay"])))
    force = fl.PlotPanel(title="foam force (N)", config=fl.PlotConfig(paths=[
        fl.PlotSeries(value=f"{TOPICS['foam']}.force_n", label="force N", enabled=True),
        fl.PlotSeries(value=f"{TOPICS['foam']}.delta_m", label="deformation m",
                      enabled=False)], show_legend=True))
    states = fl.StateTransitionsPanel(title="machine state", config=fl.StateTransitionsConfig(
        paths=[fl.StateTransitionsSeries(value=f"{TOPICS['state']}.state", label="state")]))
    logs = fl.LogPanel(title="events and faults")
    tags = fl.RawMessagesPanel(title="haptic tags",
                               config=fl.RawMessagesConfig(topic_path=TOPICS["tags"]))

    def split(direction, *parts):
        return fl.SplitContainer(direction=direction, items=[
            fl.SplitItem(proportion=p, content=c) for p, c in parts])

    return fl.Layout(content=split(
        "row",
        (2, split("column", (3, three_d), (1, states))),
        (2, split("column", (1, camera), (1, foam), (1, force))),
        (1, split("column", (1, logs), (1, tags)))))


def layout_json() -> str:
    """The layout file's text (pretty, stable)."""
    return json.dumps(json.loads(layout().to_json()), indent=2, sort_keys=True) + "\n"
