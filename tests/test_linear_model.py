"""Tests of labkit.linear_model: building M, D, C from equations, numeric A and B, model files."""

from __future__ import annotations

import json
import random

import numpy as np
import pytest
import sympy as sp

from labkit import symbols as S
from labkit.linear_model import LinearModel, ModelError, ModelFileError
from tests import reference

# The course's Task 5 test point and its expected derivative (testLinearSystem.m, 4 decimals).
X_TEST = np.array([1.0, 2.0, 1.0, 4.0])
U_TEST = np.array([0.1, 0.2, 1000.0])
DX_CORRECT = np.array([-72.5829, -396.7133, 396.6950, 1.0000])




def test_course_test_point(model, params):
    A, B = model.state_space(params, 1.0)
    dx = A @ X_TEST + B @ U_TEST
    # the course prints 4 decimals, so agreement to half a unit in the 4th decimal is exact agreement
    np.testing.assert_allclose(dx, DX_CORRECT, atol=5e-5, rtol=0)


def test_matrices_follow_the_course_definition(model):
    f = sp.Matrix(reference.equations())
    assert sp.simplify(model.M + f.jacobian(S.xdot)) == sp.zeros(4, 4)
    assert sp.simplify(model.D - f.jacobian(S.x)) == sp.zeros(4, 4)
    assert sp.simplify(model.C - f.jacobian(S.u)) == sp.zeros(4, 3)


def test_state_space_is_m_inverse_d(model, params):
    M, D, C = model.matrices(params, 12.0)
    A, B = model.state_space(params, 12.0)
    # round-off relative to the largest entry (C holds stiffnesses ~1e5 next to exact zeros)
    np.testing.assert_allclose(M @ A, D, rtol=0, atol=1e-12 * np.abs(D).max())
    np.testing.assert_allclose(M @ B, C, rtol=0, atol=1e-12 * np.abs(C).max())


def test_vectorised_equals_scalar(model, params):
    speeds = np.array([0.5, 3.0, 17.0, 42.0, 99.0])
    A, B = model.state_space(params, speeds)
    assert A.shape == (5, 4, 4) and B.shape == (5, 4, 3)
    for k, v in enumerate(speeds):
        a, b = model.state_space(params, float(v))
        assert a.shape == (4, 4) and b.shape == (4, 3)
        # identical floating-point operations either way, up to the batched inverse's rounding
        np.testing.assert_allclose(A[k], a, rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose(B[k], b, rtol=1e-13, atol=1e-12)


def test_parameter_arrays_broadcast(model, params):
    l2t = np.array([[-0.5], [0.0], [0.7]])
    grid = {**params.to_dict(), "l2t": l2t, "l1t": params.Lt - l2t}
    A, _ = model.state_space(grid, np.array([[5.0, 25.0]]))
    assert A.shape == (3, 2, 4, 4)
    one = model.state_space(params.with_trailer_com(0.7), 25.0)[0]
    np.testing.assert_allclose(A[2, 1], one, rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize("bad", [0.0, -3.0, np.nan, np.inf])
def test_bad_speed(model, params, bad):
    with pytest.raises(ValueError, match="vx"):
        model.state_space(params, bad)
    with pytest.raises(ValueError, match="vx"):
        model.state_space(params, np.array([1.0, bad]))


def test_trailer_vanishing_leaves_the_car(model, params):
    """A trailer with vanishing mass, inertia and tire stiffness leaves the car's own two eigenvalues."""
    vx, eps = 20.0, 1e-8
    light = params.replace(mt=params.mt * eps, It=params.It * eps, kt=params.kt * eps)
    eig = np.linalg.eigvals(model.state_space(light, vx)[0])
    kf, kr, mc, Ic, a, b = params.kf, params.kr, params.mc, params.Ic, params.l1c, params.l2c
    # the two-state single-track car, written from the textbook, not from the reference file
    Acar = np.array([
        [-2 * (kf + kr) / (mc * vx), -vx - 2 * (kf * a - kr * b) / (mc * vx)],
        [-2 * (kf * a - kr * b) / (Ic * vx), -2 * (kf * a**2 + kr * b**2) / (Ic * vx)],
    ])
    for lam in np.linalg.eigvals(Acar):
        # the coupling is proportional to eps: 1e-6 relative leaves two orders of margin
        assert np.min(np.abs(eig - lam)) < 1e-6 * abs(lam)


def test_heavy_car_leaves_a_trailer_pinned_to_a_straight_line(model, params):
    """An immovable car: the trailer swings about a hitch moving straight at vx."""
    vx, big = 15.0, 1e9
    heavy = params.replace(mc=params.mc * big, Ic=params.Ic * big)
    eig = np.linalg.eigvals(model.state_space(heavy, vx)[0])
    Lt, kt = params.Lt, params.kt
    J = params.It + params.mt * params.l1t**2           # trailer inertia about the hitch
    # J Γ'' + (2 kt Lt² / vx) Γ' + 2 kt Lt Γ = 0
    for lam in np.roots([J, 2 * kt * Lt**2 / vx, 2 * kt * Lt]):
        assert np.min(np.abs(eig - lam)) < 1e-6 * abs(lam)


# -- accepting every valid formulation ----------------------------------------------------------

def _same_dynamics(m1, m2, params):
    for vx in (2.0, 30.0):
        A1, B1 = m1.state_space(params, vx)
        A2, B2 = m2.state_space(params, vx)
        np.testing.assert_allclose(A1, A2, rtol=1e-10, atol=1e-8)
        np.testing.assert_allclose(B1, B2, rtol=1e-10, atol=1e-8)


def test_scaled_reordered_recombined_equations_give_the_same_a_b(model, params):
    f = reference.equations()
    variants = [
        [3 * f[0], -f[1], f[2] / S.mc, 7 * f[3]],
        [f[2], f[0], f[3], f[1]],
        [f[0] + f[1], f[1] - 2 * f[2], f[2], f[3] + f[0] * S.l1c],
        [sp.Eq(f[0], 0), sp.Eq(0, f[1]), f[2] * S.vx, f[3]],
    ]
    for g in variants:
        _same_dynamics(LinearModel.from_equations(g), model, params)


# -- refusing what is not a model ---------------------------------------------------------------

def test_wrong_number_of_equations():
    f = reference.equations()
    with pytest.raises(ModelError, match="exactly four.*got 3"):
        LinearModel.from_equations(f[:3])
    with pytest.raises(ModelError, match="list of four"):
        LinearModel.from_equations(f[0])


def test_unknown_symbols_are_listed():
    f = reference.equations()
    ghost, other = sp.Symbol("m_car"), sp.Symbol("zz")
    g = [f[0] + ghost * S.vyc_dot, f[1] + S.Fyhc + other * S.Ozc, f[2], f[3]]
    with pytest.raises(ModelError) as info:
        LinearModel.from_equations(g)
    text = str(info.value)
    assert "f_1" in text and "m_car" in text
    assert "f_2" in text and "zz" in text and "hitch force" in text


def test_a_home_made_symbol_with_a_code_name_is_explained():
    f = reference.equations()
    with pytest.raises(ModelError, match=r"vyc \(a symbol you made yourself.*labkit\.symbols\.vyc"):
        LinearModel.from_equations([f[0] + S.mc * sp.Symbol("vyc"), *f[1:]])


def test_a_lookalike_symbol_is_explained():
    f = reference.equations()
    lookalike = sp.Symbol("v_x")  # no positive=True: a different sympy symbol
    with pytest.raises(ModelError, match="labkit.symbols"):
        LinearModel.from_equations([f[0].subs(S.vx, lookalike), *f[1:]])


def test_nonlinear_term_is_named():
    f = reference.equations()
    # the term is printed with the code names a student types, not the LaTeX names
    with pytest.raises(ModelError, match=r"f_3 is not linear.*the term kt\*sin\(Gamma\)"):
        LinearModel.from_equations([f[0], f[1], f[2] + S.kt * sp.sin(S.Gamma), f[3]])
    with pytest.raises(ModelError, match=r"f_1 is not linear"):
        LinearModel.from_equations([f[0] + S.mc * S.vyc * S.Ozc, *f[1:]])


def test_constant_term_is_refused():
    f = reference.equations()
    with pytest.raises(ModelError, match="f_2 has a term without"):
        LinearModel.from_equations([f[0], f[1] + S.mc, f[2], f[3]])


def test_singular_mass_matrix():
    f = reference.equations()
    with pytest.raises(ModelError, match="f_4 contains no time derivative"):
        LinearModel.from_equations([f[0], f[1], f[2], S.dGamma])
    with pytest.raises(ModelError, match="singular"):
        LinearModel.from_equations([f[0], f[1], 2 * f[1], f[3]])


def test_non_expressions():
    f = reference.equations()
    with pytest.raises(ModelError, match="f_2 is the text"):
        LinearModel.from_equations([f[0], "mc*vyc", f[2], f[3]])
    with pytest.raises(ModelError, match="truth value"):
        LinearModel.from_equations([f[0], sp.Eq(1, 1), f[2], f[3]])


# -- model files --------------------------------------------------------------------------------

def test_save_and_load_round_trip(tmp_path, model, params):
    path = model.save(tmp_path / "m.json")
    loaded = LinearModel.load(path)
    _same_dynamics(loaded, model, params)
    assert [sp.simplify(a - b) for a, b in zip(loaded.equations, model.equations, strict=True)] == [0] * 4


def test_load_refuses_bad_files(tmp_path, model):
    with pytest.raises(ModelFileError, match="no model file"):
        LinearModel.load(tmp_path / "missing.json")
    path = model.save(tmp_path / "m.json")
    text = path.read_text()
    cases = {
        "garbage": ("\x00\x01not json", "not valid JSON"),
        "truncated": (text[: len(text) // 2], "not valid JSON"),
        "other json": (json.dumps({"hello": 1}), "format tag"),
        "edited": (text.replace('"sym": "m_c"', '"sym": "m_t"', 1), "checksum"),
    }
    for name, (content, fragment) in cases.items():
        bad = tmp_path / f"{name}.json"
        bad.write_text(content)
        with pytest.raises(ModelFileError, match=fragment):
            LinearModel.load(bad)


def test_crafted_file_cannot_run_code(tmp_path, model):
    """A file whose checksum is right but whose content tries to smuggle code in."""
    from labkit._model_json import _digest

    marker = tmp_path / "pwned"
    payloads = [
        {"sym": f"__import__('pathlib').Path('{marker}').touch()"},
        {"num": f"__import__('os').system('touch {marker}')"},
        {"call": ["open", str(marker)]},
    ]
    for payload in payloads:
        body = [payload, {"sym": "m_c"}, {"sym": "m_c"}, {"sym": "m_c"}]
        doc = {"format": "labkit-linear-model", "version": 1, "equations": body, "sha256": _digest(body)}
        path = tmp_path / "crafted.json"
        path.write_text(json.dumps(doc))
        with pytest.raises(ModelFileError):
            LinearModel.load(path)
        assert not marker.exists()


def test_deeply_nested_file_is_refused(tmp_path):
    from labkit._model_json import _digest

    tree: dict = {"sym": "m_c"}
    for _ in range(300):  # deeper than labkit's limit, shallow enough for json itself
        tree = {"add": [tree, {"num": "1"}]}
    body = [tree] * 4
    doc = {"format": "labkit-linear-model", "version": 1, "equations": body, "sha256": _digest(body)}
    path = tmp_path / "deep.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ModelFileError, match="too large or too deeply nested"):
        LinearModel.load(path)
    # nesting beyond what Python's json parser can recurse into
    path.write_text('{"format": "labkit-linear-model", "equations": ' + "[" * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(ModelFileError, match="nested"):
        LinearModel.load(path)


def test_random_recombinations_are_accepted(model, params):
    rng = random.Random(7)
    f = reference.equations()
    for _ in range(3):
        T = sp.Matrix(4, 4, lambda i, j: sp.Rational(rng.randint(-5, 5), rng.randint(1, 4)))
        if T.det() == 0:
            continue
        g = list(T * sp.Matrix(f))
        _same_dynamics(LinearModel.from_equations(g), model, params)


# -- models that break down at particular parameter values ----------------------------------------

def test_an_equation_vanishing_at_table_1_is_refused():
    f = reference.equations()
    with pytest.raises(ModelError, match="f_3 vanishes when l2t = 0"):
        LinearModel.from_equations([f[0], f[1], S.l2t * f[2], f[3]])
    with pytest.raises(ModelError, match="f_2 divides by l2t"):
        LinearModel.from_equations([f[0], f[1] / S.l2t, f[2], f[3]])


def test_singular_at_given_values_is_a_model_error(params):
    f = reference.equations()
    # valid for every stiffness except the Table 1 one, where f_3 becomes 0 = 0
    m = LinearModel.from_equations([f[0], f[1], f[2] * (S.kt - 40000) / S.kt, f[3]])
    with pytest.raises(ModelError, match="singular at these parameter values.*kt=40000"):
        m.state_space(params, 10.0)
    m.state_space(params.replace(kt=30000.0), 10.0)  # fine elsewhere


def test_division_by_zero_at_given_values_is_a_model_error(params):
    f = reference.equations()
    m = LinearModel.from_equations([f[0] / (S.kf - S.kr + 1), *f[1:]])
    with pytest.raises(ModelError, match="divide by zero"):
        m.state_space(params.replace(kr=params.kf + 1), 10.0)


def test_complex_and_matrix_input():
    f = reference.equations()
    with pytest.raises(ModelError, match="imaginary unit"):
        LinearModel.from_equations([f[0] * sp.I, *f[1:]])
    # a column of four equations is as good as a list
    LinearModel.from_equations(sp.Matrix(f))


@pytest.mark.parametrize(("payload", "fragment"), [
    ({"num": "1/0"}, "bad number"),
    ({"sym": ["m_c"]}, "unknown symbol"),
    ({"pow": [{"add": [{"sym": "m_c"}, {"sym": "m_t"}]}, {"num": "100000"}]}, "unexpected power"),
    ({"pow": [{"sym": "m_c"}, {"sym": "m_t"}]}, "unexpected power"),
])
def test_checksummed_but_malformed_files(tmp_path, payload, fragment):
    from labkit._model_json import _digest

    body = [payload, {"sym": "m_c"}, {"sym": "m_c"}, {"sym": "m_c"}]
    doc = {"format": "labkit-linear-model", "version": 1, "equations": body, "sha256": _digest(body)}
    path = tmp_path / "odd.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ModelFileError, match=fragment):
        LinearModel.load(path)


# ---------------------------------------------------------------------------------------------
# bounded work on crafted model files, and save() refusing what load() refuses


def _write_model_file(path, body):
    from labkit._model_json import _digest

    doc = {"format": "labkit-linear-model", "version": 1, "equations": body, "sha256": _digest(body)}
    path.write_text(json.dumps(doc))
    return path


def _tower(levels=60):
    tree = {"sym": "m_c"}
    for _ in range(levels):
        tree = {"pow": [tree, {"num": "12"}]}
    return tree


_TWELVE = {"add": [{"sym": str(s)} for s in S.PARAMETERS.values()]}


@pytest.mark.parametrize(("payload", "fragment"), [
    (_tower(), "too large"),                                           # (mc^12)^12... = mc^(12^60)
    ({"pow": [{"pow": [{"pow": [{"num": "7"}, {"num": "12"}]}, {"num": "12"}]}, {"num": "12"}]},
     "too large"),                                                     # 7^(12^3): a huge integer
    ({"pow": [_TWELVE, {"num": "12"}]}, "too large"),                   # 12 terms to the 12th
    ({"mul": [{"num": "1e999999"}, {"sym": "m_c"}]}, "out of range"),
    ({"mul": [{"num": "1e-999999"}, {"sym": "m_c"}]}, "out of range"),
    ({"mul": [{"num": "9" * 5000}, {"sym": "m_c"}]}, "too long"),
])
def test_crafted_model_files_are_refused_quickly(tmp_path, model, payload, fragment):
    import time

    from labkit._model_json import _to_tree

    body = [{"add": [_to_tree(model.equations[0]), payload]}] + \
        [_to_tree(e) for e in model.equations[1:]]
    path = _write_model_file(tmp_path / "crafted.json", body)
    start = time.perf_counter()
    with pytest.raises(ModelFileError, match=fragment):
        LinearModel.load(path)
    assert time.perf_counter() - start < 1.0  # bounded before sympy builds anything big


def test_save_refuses_what_load_would_refuse(tmp_path, model):
    f = list(model.equations)
    odd = LinearModel.from_equations([f[0] * S.mc**13, *f[1:]])  # a valid model, an odd power
    target = tmp_path / "m.json"
    with pytest.raises(ModelFileError, match="load"):
        odd.save(target)
    assert list(tmp_path.iterdir()) == []


def test_save_into_a_missing_folder_or_onto_a_folder(tmp_path, model):
    with pytest.raises(ModelFileError, match="does not exist"):
        model.save(tmp_path / "nope" / "m.json")
    (tmp_path / "m.json").mkdir()
    with pytest.raises(ModelFileError, match="is a folder"):
        model.save(tmp_path / "m.json")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.json"]  # no .tmp left behind
    with pytest.raises(TypeError, match="path"):
        model.save(3)


# ---------------------------------------------------------------------------------------------
# arguments named in errors


@pytest.mark.parametrize("bad", ["fast", None, True, 1 + 2j, np.array([10.0, 20 + 1j]),
                                 np.array(["a", "b"]), object()])
def test_speeds_that_are_not_numbers_are_named(model, params, bad):
    with pytest.raises(ValueError, match="vx") as info:
        model.state_space(params, bad)
    message = str(info.value)
    assert "could not convert" not in message and "got nan" not in message, message


@pytest.mark.parametrize(("change", "fragment"), [
    ({"mc": -1700}, "'mc'.*positive"),
    ({"kt": np.nan}, "'kt'.*finite"),
    ({"l2t": -6.5}, "L_t"),
    ({"It": np.array([3000.0, -1.0])}, "'It'.*positive"),
    ({"mc": "heavy"}, "'mc'"),
    ({"mc": 1 + 1j}, "'mc'"),
    ({"m_c": 1700}, "unknown parameter.*m_c"),
])
def test_a_mapping_of_parameters_is_validated_like_params(model, params, change, fragment):
    values = {**params.to_dict(), **change}
    with pytest.raises(ValueError, match=fragment):
        model.state_space(values, 20.0)


def test_parameter_arrays_of_the_wrong_shape_are_named(model, params):
    values = {**params.to_dict(), "mc": np.ones(3) * 1700, "mt": np.ones(4) * 2000}
    with pytest.raises(ValueError, match=r"do not broadcast.*mc \(3,\).*mt \(4,\)"):
        model.state_space(values, 20.0)
    with pytest.raises(ValueError, match=r"vx \(shape \(2,\)\)"):
        model.state_space({**params.to_dict(), "mc": np.ones(3) * 1700}, np.array([5.0, 9.0]))
