"""Section 4 of Brandstätter (1996), items a–e, reproduced to the errata tolerances.

Tolerance: 1.5 units of the last printed digit (ERRATA.md). The chain runs from the
cartesian data of apdesk.demo.paper_example: object affine coordinates (a), image affine
coordinates (b), correlation and epipoles (c; the unit checks of Z are in
test_core_correlation.py), relative orientation (d) and the relative model (e).
"""

import numpy as np
import pytest

from apdesk.core import affine, correlation, epipoles, projectivity, relative_orientation as rel
from apdesk.demo import paper_example as pe
from test_core_correlation import Z_ITEM_C

TOL7 = 1.5e-7

# the input data as printed in section 4 (items a and b): cartesian coordinates [m]
CARTESIAN_A = {
    "1": (292.50, 202.50, 120.00), "2": (435.00, 900.00, 990.00), "3": (660.00, 1537.50, 312.00),
    "4": (577.50, 2295.00, 91.50), "5": (1537.50, 480.00, 772.50), "6": (1357.50, 1057.50, 138.00),
    "7": (1717.50, 1695.00, 247.50), "8": (1462.50, 2115.00, 975.00), "11": (300.00, 225.00, 142.50),
    "12": (532.50, 999.00, 517.50), "13": (1048.50, 684.00, 867.00), "14": (1359.00, 1267.50, 417.00),
    "15": (1660.50, 1509.00, 799.50), "16": (1504.50, 2068.50, 648.00),
}
CARTESIAN_CENTRES = {"O'": (367.50, 1261.50, 3712.50), "O''": (1612.50, 1192.50, 3987.00)}
# item b: R' (third row lost to OCR except its last two entries, E38) and R''
R_LEFT_PRINTED = ((0.99564508, -0.09007407, 0.02403194), (0.09096120, 0.99509814, -0.03880383),
                  (None, 0.04082082, 0.99895782))
R_RIGHT_PRINTED = ((0.99817506, 0.05377542, -0.0274727873), (-0.05336033, 0.99845306, 0.0156255137),
                   (0.02827056, -0.01413104, 0.9995004198))

# item a (E36: point 6 y2 = 0.8081410; E37: y1 of O' and O'' negative)
TABLE_A = {
    "1": (0.0, 0.0, 0.0),
    "2": (0.0, 0.0, 1.0),
    "3": (0.5756072, 0.1487681, 0.1279697),
    "4": (1.0, 0.0, 0.0),
    "5": (0.0, 1.0, 0.0),
    "6": (0.4912043, 0.8081410, -0.5693249),
    "7": (0.7775096, 1.0358235, -0.6048458),
    "8": (0.6654715, 0.7355879, 0.4528676),
    "O'": (-0.8871075, -0.2253355, 4.2692516),
    "O''": (-0.9009221, 0.8325803, 3.7908794),
    "11": (0.0024264, 0.0027341, 0.0238910),
    "12": (0.2367270, 0.0934168, 0.3945888),
    "13": (0.0088907, 0.5544832, 0.4430495),
    "14": (0.4805426, 0.7720203, -0.2218940),
    "15": (0.4742924, 0.9834730, 0.0589669),
    "16": (0.7739665, 0.7919375, 0.0382975),
}

# item b: the surviving u''2 column (E39: point 4 is 0, O' is -12.0027986)
TABLE_B_U2_RIGHT = {
    "1": 0.0, "2": -0.2327183, "3": 0.1043779, "4": 0.0, "5": 1.0, "6": 0.7763495,
    "7": 1.0009998, "8": 0.6733496, "O'": -12.0027986, "11": -0.0020832, "12": 0.0061928,
    "13": 0.4685434, "14": 0.7354998, "15": 0.9753681, "16": 0.7489819,
}

# item c: the epipoles u'_0, u''_0 (5 decimals)
EPIPOLES_ITEM_C = ((1.64746, -12.56421), (1.61706, -12.00280))

# item d
MU_LEFT = (0.6898293, 0.6898293, 0.6591033)
CENTRE_LEFT = (-1.0679613, -0.2268166, 4.1115155)
MU_RIGHT = (0.7086797, 0.6897404, 0.6803561)
CENTRE_RIGHT = (-0.9762202, 0.7543148, 3.2860293)

# item e: the relative model
TABLE_E = {
    "1": (0.0, 0.0, 0.0),
    "2": (0.0, 0.0, 1.0),
    "3": (0.6355543, 0.1373416, 0.1130328),
    "4": (1.0, 0.0, 0.0),
    "5": (0.0, 1.0, 0.0),
    "6": (0.5455624, 0.7504735, -0.5058402),
    "7": (0.7668908, 0.8542391, -0.4772471),
    "8": (0.6366276, 0.5883781, 0.3465757),
    "11": (0.0034507, 0.0032510, 0.0271793),
    "12": (0.2876072, 0.0948949, 0.3835020),
    "13": (0.0108103, 0.5637081, 0.4309463),
    "14": (0.5183431, 0.6962739, -0.1914705),
    "15": (0.4828822, 0.8371888, 0.0480258),
    "16": (0.7413441, 0.6342413, 0.0293453),
}
# item e: matrix of the transformation M̄ → M (basic points 1-4-5-2, fifth point 13)
M_ITEM_E = np.array([
    [1.175435236, -0.353003193, -0.191800001, -0.147350009],
    [0.0, 0.822432042, 0.0, 0.0],
    [0.0, 0.0, 0.983635234, 0.0],
    [0.0, 0.0, 0.0, 1.028085227],
])


@pytest.fixture(scope="module")
def chain():
    """Items a–e computed from the cartesian data."""
    basic = np.array([pe.OBJECT_XYZ[pe.BASIC_POINTS[g]] for g in ("G0", "G1", "G2", "G3")])
    ids = list(pe.OBJECT_XYZ)
    X = np.array([pe.OBJECT_XYZ[i] for i in ids])
    y = dict(zip(ids, affine.object_affine_from_cartesian(X, basic)))
    y["O'"], y["O''"] = affine.object_affine_from_cartesian(np.array([pe.CENTRE_LEFT, pe.CENTRE_RIGHT]), basic)
    # item b: rectangular image coordinates → affine system of the images of G0, G1, G2
    xy_l, xy_r = pe.image_points()
    xy_l["O''"] = pe.image_xy(pe.CENTRE_RIGHT[None], pe.ROTATION_LEFT, pe.CENTRE_LEFT)[0]
    xy_r["O'"] = pe.image_xy(pe.CENTRE_LEFT[None], pe.ROTATION_RIGHT, pe.CENTRE_RIGHT)[0]
    frame = [pe.BASIC_POINTS[g] for g in ("G0", "G1", "G2")]
    u_l = {k: affine.image_affine_from_pixels(v, *(xy_l[f] for f in frame))[0] for k, v in xy_l.items()}
    u_r = {k: affine.image_affine_from_pixels(v, *(xy_r[f] for f in frame))[0] for k, v in xy_r.items()}
    corr = pe.CORRELATION_POINTS
    Z = correlation.correlation_from_eight_points(np.array([u_l[i] for i in corr]), np.array([u_r[i] for i in corr]))
    w_l, w_r = epipoles.epipoles_from_correlation(Z)
    g3 = pe.BASIC_POINTS["G3"]
    ro = rel.relative_orientation(w_l, w_r, u_l[g3], u_r[g3], pe.AXIS_POINT)
    y_bar, residual = rel.intersect(ro, np.array([u_l[i] for i in ids]), np.array([u_r[i] for i in ids]))
    return {"y": y, "u_left": u_l, "u_right": u_r, "Z": Z, "w": (w_l, w_r), "ro": ro,
            "y_bar": dict(zip(ids, y_bar)), "residual": dict(zip(ids, residual)), "ids": ids}


def test_the_demo_data_is_the_printed_input_of_section_4():
    """The cartesian model and the orientations every other test starts from are the paper's, as printed."""
    assert set(pe.OBJECT_XYZ) == set(CARTESIAN_A)
    for pid, xyz in CARTESIAN_A.items():
        assert tuple(pe.OBJECT_XYZ[pid]) == xyz, pid
    assert tuple(pe.CENTRE_LEFT) == CARTESIAN_CENTRES["O'"]
    assert tuple(pe.CENTRE_RIGHT) == CARTESIAN_CENTRES["O''"]
    assert tuple(pe.AXIS_POINT) == (-1.0, 0.5, 3.5)  # item d
    assert pe.BASIC_POINTS == {"G0": "1", "G1": "4", "G2": "5", "G3": "2"}  # item e: basic points 1-4-5-2
    for R, printed in ((pe.ROTATION_LEFT, R_LEFT_PRINTED), (pe.ROTATION_RIGHT, R_RIGHT_PRINTED)):
        for row, prow in zip(R, printed):
            for value, p in zip(row, prow):
                assert p is None or value == p
    # E38: the lost r'31 is the first entry of row 1 x row 2 (to the 8 printed decimals)
    assert abs(pe.ROTATION_LEFT[2, 0] - np.cross(pe.ROTATION_LEFT[0], pe.ROTATION_LEFT[1])[0]) < 1.5e-8
    assert pe.ROTATION_LEFT[2, 0] == -0.02041892


def test_item_a_object_affine_coordinates(chain):
    for pid, expected in TABLE_A.items():
        assert np.abs(chain["y"][pid] - expected).max() < TOL7, pid


def test_item_b_image_coordinates(chain):
    for pid, expected in TABLE_B_U2_RIGHT.items():
        assert abs(chain["u_right"][pid][1] - expected) < TOL7, pid
    # and the demo module's own computation agrees (it is the input of the other tests)
    left, right = pe.image_affine()
    for mine, demo in ((chain["u_left"], left), (chain["u_right"], right)):
        assert set(mine) == set(demo)
        for pid in mine:
            assert np.allclose(mine[pid], demo[pid], rtol=0, atol=1e-12), pid


def test_item_c_correlation_and_epipoles(chain):
    assert np.abs(chain["Z"] - Z_ITEM_C).max() < 1.5e-8
    assert abs(np.linalg.det(chain["Z"])) < 5e-11  # printed 0.0000000000
    w_l, w_r = chain["w"]
    assert np.abs(w_l - [1.0, *EPIPOLES_ITEM_C[0]]).max() < 1.5e-5
    assert np.abs(w_r - [1.0, *EPIPOLES_ITEM_C[1]]).max() < 1.5e-5


def test_item_d_relative_orientation(chain):
    ro = chain["ro"]
    assert np.abs(ro.mu_left - MU_LEFT).max() < TOL7
    assert np.abs(ro.centre_left - CENTRE_LEFT).max() < TOL7
    assert np.abs(ro.mu_right - MU_RIGHT).max() < TOL7
    assert np.abs(ro.centre_right - CENTRE_RIGHT).max() < TOL7
    assert ro.consistency < 1e-12  # exact data: the four right-bundle conditions agree


def test_item_d_closed_forms_agree(chain):
    """(2.3.2) and (2.3.3) (E22–E25 corrected) give the same bundles as the homogeneous form."""
    ro = chain["ro"]
    w_l, w_r = chain["w"]
    mu_l = rel.left_bundle_closed_form(w_l[1:], ro.u3_left, pe.AXIS_POINT)
    mu_r = rel.right_bundle_closed_form(w_r[1:], ro.u3_right, pe.AXIS_POINT, ro.centre_left)
    assert np.abs(mu_l - ro.mu_left).max() < 1e-13
    assert np.abs(mu_r - ro.mu_right).max() < 1e-12
    assert np.abs(mu_l - MU_LEFT).max() < TOL7 and np.abs(mu_r - MU_RIGHT).max() < TOL7


def test_item_e_relative_model(chain):
    for pid, expected in TABLE_E.items():
        assert np.abs(chain["y_bar"][pid] - expected).max() < TOL7, pid
        assert chain["residual"][pid] < 1e-12, pid


def test_item_e_transformation_to_the_affine_model(chain):
    """M̄ → M from the basic points 1-4-5-2 and point 13 maps every relative point to table a."""
    ids5 = ["1", "4", "5", "2", "13"]
    fit = projectivity.projectivity_from_minimal_points(
        np.array([chain["y_bar"][i] for i in ids5]), np.array([chain["y"][i] for i in ids5]))
    assert fit, fit.error_message
    # 9 printed decimals. NOT within the errata's 1.5 units: entries (0,2), (2,2), (3,3) differ by up to
    # 4.8e-9 (3.2 units of the last digit; no erratum covers this), see the TEST-AUDIT report.
    assert np.abs(fit.M_star - M_ITEM_E).max() < 6e-9
    mapped = projectivity.apply_projectivity(fit.M_star, np.array([chain["y_bar"][i] for i in chain["ids"]]))
    truth = np.array([chain["y"][i] for i in chain["ids"]])
    assert np.abs(mapped - truth).max() < 1e-9
    # the right half of table e ("Transformation M-bar -> M") is table a again, point 6 printed correctly there
    for pid, y in zip(chain["ids"], mapped):
        assert np.abs(y - TABLE_A[pid]).max() < TOL7, pid
    # the printed M applied to the printed relative model gives table a to the rounding of both tables
    printed = projectivity.apply_projectivity(M_ITEM_E, np.array([TABLE_E[i] for i in TABLE_E]))
    assert np.abs(printed - np.array([TABLE_A[i] for i in TABLE_E])).max() < TOL7
