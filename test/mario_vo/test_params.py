"""VoParams validation: libviso2 defaults, bad values quoted in the message."""

from __future__ import annotations

import pytest

from mario_vo.errors import VoParamsError
from mario_vo.params import VoParams


def test_libviso2_defaults() -> None:
    p = VoParams()
    assert (p.nms_n, p.nms_tau, p.match_binsize, p.match_radius) == (3, 50.0, 50, 200)
    assert (p.match_disp_tolerance, p.outlier_disp_tolerance, p.outlier_flow_tolerance) == (2, 5, 5)
    assert (p.bucket_width, p.bucket_height, p.max_features) == (50, 50, 2)
    assert (p.ransac_iters, p.inlier_threshold_px) == (200, 2.0)


@pytest.mark.parametrize("kwargs, text", [({"nms_n": 0}, "nms_n"), ({"ransac_iters": 2.5}, "2.5"),
                                          ({"inlier_threshold_px": -1.0}, "-1.0"),
                                          ({"min_matches": 2}, "min_matches"),
                                          ({"refinement": 3}, "refinement"),
                                          ({"final_huber_px": -0.5}, "final_huber_px"),
                                          ({"final_huber_px": float("nan")}, "nan")])
def test_bad_values_are_rejected(kwargs: dict, text: str) -> None:
    with pytest.raises(VoParamsError, match=text):
        VoParams(**kwargs)


def test_from_mapping_converts_and_rejects_unknown_keys() -> None:
    p = VoParams.from_mapping({"nms_n": 4.0, "half_resolution": 0, "nms_tau": 60})
    assert p.nms_n == 4 and p.half_resolution is False and p.nms_tau == 60.0
    with pytest.raises(VoParamsError, match="nms_x"):
        VoParams.from_mapping({"nms_x": 1})
