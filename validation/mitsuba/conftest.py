"""pytest set-up for the Mitsuba validation's own tests: activates the variant once
(`PEMLIGHT_MITSUBA_VARIANT` = auto | llvm_ad_rgb | scalar_rgb, default auto, see variant.py)
and registers the Phong and glTF plugins before any test module touches `mitsuba`."""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import variant  # noqa: E402

VARIANT, VARIANT_INFO = variant.select_variant(os.environ.get("PEMLIGHT_MITSUBA_VARIANT", "auto"))

import gltf_brdf  # noqa: E402
import phong  # noqa: E402

phong.register()
gltf_brdf.register()


def pytest_report_header(config):
    return f"mitsuba validation: {VARIANT_INFO}"
