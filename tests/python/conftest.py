# Shared fixtures: the flow4d command (FLOW4D_CLI, set by CTest) and a generated log with ground truth.
import os
import subprocess

import pytest


@pytest.fixture(scope="session")
def cli():
    path = os.environ.get("FLOW4D_CLI")
    if not path or not os.path.exists(path):
        pytest.fail("FLOW4D_CLI must name the built flow4d command (CTest sets it)")
    return path


@pytest.fixture(scope="session")
def scene(cli, tmp_path_factory):
    path = str(tmp_path_factory.mktemp("scene") / "scene.h5")
    subprocess.run([cli, "synth", "--out", path, "--frames", "4", "--seed", "11"], check=True, capture_output=True)
    return path


def has_vulkan():
    import flow4d

    try:
        return any(d["usable"] for d in flow4d.list_devices())
    except flow4d.Error:
        return False


@pytest.fixture(scope="session")
def vulkan_available():
    if not has_vulkan():
        if os.environ.get("FLOW4D_REQUIRE_DEVICE") == "1":
            pytest.fail("FLOW4D_REQUIRE_DEVICE=1 but no usable Vulkan device")
        pytest.skip("no usable Vulkan device (missing hardware)")
    return True
