//! The paper's sweeps, built into the binary so that `reproduce` runs anywhere; they are
//! read as if they stood at `sweeps/` of the checkout (their model files are found the
//! same way, and outputs name them so).

use std::path::{Component, Path, PathBuf};

use crate::config::Files;

macro_rules! embedded {
    ($($path:literal),* $(,)?) => {
        &[$(($path, include_str!(concat!("../../../", $path)))),*]
    };
}

/// Every file `reproduce` reads, by its path in the checkout.
pub const PAPER_FILES: &[(&str, &str)] = embedded!(
    "sweeps/paper/catalogue.toml",
    "sweeps/paper/fig02-oscillator.toml",
    "sweeps/paper/fig08-moving-mass.toml",
    "sweeps/paper/fig08-rigid-car.toml",
    "sweeps/paper/fig10-speed.toml",
    "sweeps/paper/fig11-span-ratio.toml",
    "sweeps/paper/fig13-contact-stiffness.toml",
    "sweeps/paper/table2-boundary.toml",
    "sweeps/paper/table2-boundary-nominal.toml",
    "sweeps/paper/beyond-map.toml",
    "sweeps/paper/fig08-rigid-car-plate.toml",
    "sweeps/paper/fig10-speed-plate.toml",
    "sweeps/paper/table2-boundary-plate.toml",
    "sweeps/paper/table2-boundary-plate-nominal.toml",
    "sweeps/paper/torsion-plate.toml",
    "sweeps/paper/torsion-beam.toml",
    "sweeps/paper-structure.toml",
    "sweeps/paper-structure-nominal.toml",
    "sweeps/paper-plate.toml",
    "sweeps/paper-plate-nominal.toml",
);

/// The built-in copies.
pub struct Embedded;

/// `a/b/../c` → `a/c`.
fn normal(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::ParentDir => {
                out.pop();
            }
            Component::CurDir => {}
            other => out.push(other),
        }
    }
    out
}

impl Files for Embedded {
    fn read(&self, path: &Path) -> std::io::Result<String> {
        let want = normal(path);
        PAPER_FILES
            .iter()
            .find(|(p, _)| Path::new(p) == want)
            .map(|(_, text)| text.to_string())
            .ok_or_else(|| {
                std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    format!("{} is not among the built-in paper sweeps", path.display()),
                )
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_paper_sweep_is_built_in_and_the_catalogue_parses() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/paper");
        for e in std::fs::read_dir(&dir).unwrap() {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            let path = format!("sweeps/paper/{name}");
            assert!(
                PAPER_FILES.iter().any(|(p, _)| *p == path),
                "{path} is not built into the binary"
            );
        }
        let text = Embedded
            .read(Path::new("sweeps/paper/../paper-structure.toml"))
            .unwrap();
        assert!(text.contains("[structure]"));
        let c = crate::app::reproduce::catalogue::Catalogue::parse(
            &Embedded
                .read(Path::new("sweeps/paper/catalogue.toml"))
                .unwrap(),
            "catalogue.toml",
        )
        .unwrap();
        // The paper's 14 figures, then Figs. 8 and 10 on the plate model.
        assert_eq!(c.figure.len(), 16);
    }
}
