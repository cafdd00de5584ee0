"""Tests of scenes.py's conventions against docs/design.md (no Mitsuba rendering)."""

import math

import numpy as np

import scenes

# float64 trigonometry of unit vectors.
DIR_TOL = 1e-12


def test_equirect_directions_follow_design():
    """u = 0.25, v = 0.5 looks at +X; u = 0 at −Z; u = 0.5 at +Z; v = 0 at +Y (docs/design.md)."""
    for conv in ("pemlight", "mitsuba"):
        d = scenes.equirect_directions(8, 5, conv)
        assert np.all(np.abs(np.linalg.norm(d, axis=-1) - 1.0) < DIR_TOL)
    # Width 2 puts column centres at u = 0.25 and 0.75; Mitsuba's 3 rows at v = 0, ½, 1.
    d = scenes.equirect_directions(2, 3, "mitsuba")  # rows at v = 0, ½, 1
    assert np.allclose(d[1, 0], [1.0, 0.0, 0.0], atol=DIR_TOL)
    assert np.allclose(d[1, 1], [-1.0, 0.0, 0.0], atol=DIR_TOL)
    assert np.allclose(d[0, 0], [0.0, 1.0, 0.0], atol=DIR_TOL)
    assert np.allclose(d[2, 1], [0.0, -1.0, 0.0], atol=DIR_TOL)
    # pemlight rows sit half a texel inside the poles.
    p = scenes.equirect_directions(2, 3, "pemlight")
    assert math.isclose(p[0, 0, 1], math.cos(math.pi / 6.0), abs_tol=DIR_TOL)


def test_cube_coords_invert_face_directions():
    """cube_face_coords ∘ cube_face_direction is the identity inside each face, and the face
    centres look along the axes in Vulkan order +X, −X, +Y, −Y, +Z, −Z (cube.rs)."""
    axes = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    rng = np.random.default_rng(3)
    a, b = rng.uniform(-0.99, 0.99, size=(2, 200))
    for face in range(6):
        centre = scenes.cube_face_direction(face, np.zeros(1), np.zeros(1))[0]
        assert np.allclose(centre, axes[face])
        d = scenes.cube_face_direction(face, a, b)
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        f, a2, b2 = scenes.cube_face_coords(d)
        assert np.all(f == face)
        assert np.allclose(a2, a, atol=1e-12) and np.allclose(b2, b, atol=1e-12)


def test_cube_face_orientation_matches_cube_rs():
    """Spot values of cube.rs `Face::direction`: +X at (a, b) = (1, 1) is (1, −1, −1), +Y at
    (1, 1) is (1, 1, 1), −Z at (1, 1) is (−1, −1, −1)."""
    one = np.ones(1)
    assert np.allclose(scenes.cube_face_direction(0, one, one)[0], [1, -1, -1])
    assert np.allclose(scenes.cube_face_direction(2, one, one)[0], [1, 1, 1])
    assert np.allclose(scenes.cube_face_direction(5, one, one)[0], [-1, -1, -1])


# A constant map is represented exactly (the texel mean of a constant is the constant).
CONST_TOL = 1e-12


def test_cube_lookup_of_a_constant_and_of_a_linear_map():
    """The cube emulation returns a constant map exactly, and for L = 1 + d·(0, 0, 1) it returns
    the texel mean, within half a texel's variation (2/R rad at most) of L itself."""
    const = scenes.cube_texel_means(lambda d: np.full(d.shape[:-1] + (3,), 0.7), 8, k=2)
    assert np.all(np.abs(const - 0.7) < CONST_TOL)
    size = 16
    cube = scenes.cube_texel_means(lambda d: np.repeat(1.0 + d[..., 2:3], 3, axis=-1), size, k=4)
    rng = np.random.default_rng(5)
    d = rng.normal(size=(500, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    got = scenes.cube_lookup(cube, d)[:, 0]
    assert np.all(np.abs(got - (1.0 + d[:, 2])) <= 2.0 / size)


def test_meshes_are_closed_and_outward():
    """Every box face and sphere triangle winds counter-clockwise seen from outside (its
    geometric normal agrees with the vertex normals), and the plane faces +Y."""
    for name, (p, n, t) in scenes.MESHES.items():
        e1 = p[t[:, 1]] - p[t[:, 0]]
        e2 = p[t[:, 2]] - p[t[:, 0]]
        ng = np.cross(e1, e2)
        area = np.linalg.norm(ng, axis=1)
        assert np.all(area > 0.0), name
        mean_n = n[t].mean(axis=1)
        assert np.all(np.sum(ng * mean_n, axis=1) > 0.0), name
    p, n, _ = scenes.MESHES["ground"]
    assert np.allclose(n, [0.0, 1.0, 0.0])


def test_representation_residual_of_a_constant_is_zero():
    """With L constant the piecewise-constant cube is exact: the residual is rounding only."""
    saved = scenes.env_radiance
    try:
        scenes.env_radiance = lambda d: np.full(d.shape[:-1] + (3,), 0.5)
        rep = scenes.representation_residual(face_size=8, n_dirs=4, k=2)
    finally:
        scenes.env_radiance = saved
    assert rep["diffuse"] < 1e-12 and rep["glossy"] < 1e-12


def test_pemlight_scene_files_carry_each_cases_materials(tmp_path):
    """The scene TOML of every case parses and gives each mesh its case's material: Phong's
    (kd, ks, gloss), or the glTF keys (model = "gltf", base_color, metallic, roughness,
    sheen_color, sheen_roughness) that crates/core/src/scene/file.rs reads."""
    import tomllib

    for case, materials in scenes.CASES.items():
        path = tmp_path / f"{case}.toml"
        scenes.write_pemlight_scene(path, tmp_path / "env.exr", case)
        with open(path, "rb") as f:
            doc = tomllib.load(f)
        assert [m["path"] for m in doc["mesh"]] == [f"{name}.obj" for name in materials]
        for entry, material in zip(doc["mesh"], materials.values()):
            got = entry["material"]
            if scenes.case_kind(material) == "gltf":
                assert got["model"] == "gltf"
                for key in ("base_color", "metallic", "roughness", "sheen_color", "sheen_roughness"):
                    assert np.allclose(got[key], material[key], rtol=1e-9, atol=0.0), (case, key)
            else:
                kd, ks, g = material
                assert np.allclose(got["kd"], kd) and np.allclose(got["ks"], ks) and got["gloss"] == g
