//! The built-in scenes (the JSON files under `scenes/`, compiled into the binary).

use crate::error::{RunError, SceneError};
use crate::scene::Scene;

/// (name, JSON text) of every built-in scene.
pub const BUILTIN: &[(&str, &str)] = &[
    ("paper-fig1", include_str!("../scenes/paper-fig1.json")),
    ("paper-fig2", include_str!("../scenes/paper-fig2.json")),
    (
        "paper-fig5-t5",
        include_str!("../scenes/paper-fig5-t5.json"),
    ),
    (
        "paper-velocity-rescaling",
        include_str!("../scenes/paper-velocity-rescaling.json"),
    ),
    (
        "elastic-spheres",
        include_str!("../scenes/elastic-spheres.json"),
    ),
    (
        "damped-oscillator",
        include_str!("../scenes/damped-oscillator.json"),
    ),
    (
        "damped-oscillator-nonequilibrium",
        include_str!("../scenes/damped-oscillator-nonequilibrium.json"),
    ),
    (
        "cubic-friction",
        include_str!("../scenes/cubic-friction.json"),
    ),
    (
        "stiffness-ramp",
        include_str!("../scenes/stiffness-ramp.json"),
    ),
    (
        "stiffness-ramp-crooks",
        include_str!("../scenes/stiffness-ramp-crooks.json"),
    ),
    (
        "dissipative-spheres",
        include_str!("../scenes/dissipative-spheres.json"),
    ),
    (
        "granular-stiffness-ramp",
        include_str!("../scenes/granular-stiffness-ramp.json"),
    ),
];

/// Every built-in scene, parsed.
pub fn builtin() -> Vec<Scene> {
    BUILTIN
        .iter()
        .map(|(name, text)| {
            Scene::from_json(text)
                .unwrap_or_else(|e| panic!("built-in scene {name} is invalid: {e}"))
        })
        .collect()
}

/// A built-in scene by name, or a scene file by path.
pub fn load(name_or_path: &str) -> Result<Scene, RunError> {
    if let Some((_, text)) = BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
        return Ok(Scene::from_json(text)?);
    }
    let text = std::fs::read_to_string(name_or_path).map_err(|source| {
        if source.kind() == std::io::ErrorKind::NotFound {
            RunError::Scene(SceneError::new(
                "scene",
                format!(
                    "`{name_or_path}` is neither a built-in scene (see `noneq scenes`) nor a file"
                ),
            ))
        } else {
            RunError::Io {
                path: name_or_path.to_string(),
                source,
            }
        }
    })?;
    Ok(Scene::from_json(&text)?)
}
