//! Scenes shipped with grainflow (embedded in the binary) and loading a scene by path or name.

use grainflow_runtime::config::scene::Scene;
use std::path::PathBuf;

/// Embedded scenes: name and YAML text (the files under `scenarios/`).
pub const SCENES: &[(&str, &str)] = &[
    (
        "coupled_oscillators",
        include_str!("../scenarios/coupled_oscillators.yaml"),
    ),
    (
        "single_oscillator",
        include_str!("../scenarios/single_oscillator.yaml"),
    ),
    (
        "dem_settle_3d",
        include_str!("../scenarios/dem_settle_3d.yaml"),
    ),
    (
        "dem_collision",
        include_str!("../scenarios/dem_collision.yaml"),
    ),
    (
        "dem_oedometer_2d",
        include_str!("../scenarios/dem_oedometer_2d.yaml"),
    ),
    (
        "dem_impact_2d",
        include_str!("../scenarios/dem_impact_2d.yaml"),
    ),
    (
        "dem_simple_shear_3d",
        include_str!("../scenarios/dem_simple_shear_3d.yaml"),
    ),
    (
        "gem_oedometer_2d",
        include_str!("../scenarios/gem_oedometer_2d.yaml"),
    ),
    (
        "gem_local_2d",
        include_str!("../scenarios/gem_local_2d.yaml"),
    ),
    (
        "gem_oedometer_3d",
        include_str!("../scenarios/gem_oedometer_3d.yaml"),
    ),
    (
        "sph_angle_of_repose",
        include_str!("../scenarios/sph_angle_of_repose.yaml"),
    ),
    (
        "sph_inclined_plane",
        include_str!("../scenarios/sph_inclined_plane.yaml"),
    ),
    (
        "sph_column_collapse",
        include_str!("../scenarios/sph_column_collapse.yaml"),
    ),
    (
        "sph_column_collapse_glass",
        include_str!("../scenarios/sph_column_collapse_glass.yaml"),
    ),
    (
        "sph_collapse_incline",
        include_str!("../scenarios/sph_collapse_incline.yaml"),
    ),
    (
        "gem_impact_2d",
        include_str!("../scenarios/gem_impact_2d.yaml"),
    ),
    (
        "gas_dustybox",
        include_str!("../scenarios/gas_dustybox.yaml"),
    ),
    (
        "gas_momentum",
        include_str!("../scenarios/gas_momentum.yaml"),
    ),
    ("gas_darcy", include_str!("../scenarios/gas_darcy.yaml")),
    (
        "gas_fluidisation",
        include_str!("../scenarios/gas_fluidisation.yaml"),
    ),
    ("gas_jet_bed", include_str!("../scenarios/gas_jet_bed.yaml")),
    (
        "gas_bed_rest",
        include_str!("../scenarios/gas_bed_rest.yaml"),
    ),
    (
        "rocket_plume_coarse",
        include_str!("../scenarios/rocket_plume_coarse.yaml"),
    ),
    (
        "rocket_plume",
        include_str!("../scenarios/rocket_plume.yaml"),
    ),
];

/// The scene `grainflow run` runs when given none: the coupled rocket plume of ch. 6.2.2
/// (gas + drag + sand + crater), coarse, 75 ms.
pub const DEFAULT_SCENE: &str = "rocket_plume_coarse";

/// Reads a scene from a file path, or an embedded scene by name. Returns the scene and the
/// directory relative paths in it resolve against.
pub fn load(arg: Option<&str>, overrides: &[String]) -> Result<(Scene, PathBuf), String> {
    let arg = arg.unwrap_or(DEFAULT_SCENE);
    let path = PathBuf::from(arg);
    if path.exists() {
        let text = std::fs::read_to_string(&path)
            .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
        let base = path.parent().map(|p| p.to_path_buf()).unwrap_or_default();
        let scene = Scene::from_yaml(&text, arg, overrides).map_err(|e| e.to_string())?;
        return Ok((scene, base));
    }
    if let Some((name, text)) = SCENES
        .iter()
        .find(|(n, _)| *n == arg || format!("{n}.yaml") == arg)
    {
        let scene = Scene::from_yaml(text, &format!("scenarios/{name}.yaml"), overrides)
            .map_err(|e| e.to_string())?;
        return Ok((scene, PathBuf::from(".")));
    }
    Err(format!(
        "no scene file `{arg}` and no embedded scene of that name; embedded scenes: {}",
        SCENES
            .iter()
            .map(|(n, _)| *n)
            .collect::<Vec<_>>()
            .join(", ")
    ))
}
