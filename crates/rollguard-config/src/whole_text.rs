//! A platform file's text with its `base` chain written in.
//!
//! A file that names a `base` (a payload on a stock robot) has none of the
//! sections a fit rewrites (`[kinematics]`, `[error_bounds]`): a tool that
//! writes fitted values into a file's text line by line, keeping every
//! comment (`rollguard calibrate --out`), found nothing to replace in it and
//! wrote the file back unchanged, the fit lost. [`whole_platform_text`]
//! gives such a file as a whole one: the base chain's text (its comments
//! and every section) under the file's own name, description and header
//! comments, followed by the file's own `[[payload]]` tables. It loads as
//! the same platform, which it checks.

use std::path::Path;

use crate::platform_file::{RawPlatformFile, MAX_BASE_DEPTH};
use crate::{load_platform, parse_platform, parse_toml, platform_source, ConfigError};

/// The text of `name_or_path` (a built-in name or a path, as
/// [`load_platform`] takes it) as a whole platform file: unchanged where it
/// gives every section itself; else its base chain's sections written in
/// (module docs). The result loads as the same platform and payloads, or
/// this is an error.
pub fn whole_platform_text(name_or_path: &str) -> Result<String, ConfigError> {
    let text = whole_text_at(name_or_path, None, 0)?;
    let loaded = load_platform(name_or_path)?;
    let whole = parse_platform(name_or_path, &text)?;
    if whole.platform != loaded.platform || whole.payloads != loaded.payloads {
        return Err(ConfigError::Parse {
            source_name: name_or_path.to_string(),
            message: "its base chain, written into one file, does not load as the same platform \
                      (a `[[payload]]` header inside a string?); give every section in the file"
                .to_string(),
        });
    }
    Ok(text)
}

fn whole_text_at(
    name_or_path: &str,
    dir: Option<&Path>,
    depth: usize,
) -> Result<String, ConfigError> {
    let (text, source, file_dir) = platform_source(name_or_path, dir)?;
    let raw: RawPlatformFile = parse_toml(&source, &text)?;
    let Some(base) = &raw.base else {
        return Ok(text);
    };
    if depth >= MAX_BASE_DEPTH {
        return Err(ConfigError::Parse {
            source_name: source,
            message: format!(
                "`base` chain deeper than {MAX_BASE_DEPTH} files (a file that names itself, or a loop)"
            ),
        });
    }
    let base_text = whole_text_at(base, file_dir.as_deref(), depth + 1)?;
    // A file with a base holds only name, description, base and payload
    // tables: everything from its first `[[payload]]` header on is payloads.
    let lines: Vec<&str> = text.lines().collect();
    let first_payload = lines
        .iter()
        .position(|l| l.trim_start().starts_with("[[payload]]"))
        .unwrap_or(lines.len());
    let (preamble, payloads) = lines.split_at(first_payload);
    let mut out = String::new();
    for line in preamble {
        let t = line.trim_start();
        if t.is_empty() || t.starts_with('#') {
            out.push_str(line);
            out.push('\n');
        }
    }
    out.push_str(&format!(
        "# (`base = {}` written in: its text follows, under this file's name and\n# description, then this file's own payloads.)\n\n",
        crate::write::quoted(base)
    ));
    out.push_str(&renamed(&base_text, &raw.name, &raw.description));
    out.push('\n');
    for line in payloads {
        out.push_str(line);
        out.push('\n');
    }
    Ok(out)
}

/// `text` with its top-level `name` and `description` (before the first
/// table header) replaced; a missing description is added after the name.
fn renamed(text: &str, name: &str, description: &str) -> String {
    let mut out = String::new();
    let (mut in_tables, mut had_description) = (false, false);
    for line in text.lines() {
        let t = line.trim_start();
        in_tables |= t.starts_with('[');
        let key = t.split('=').next().unwrap_or("").trim();
        if !in_tables && !t.starts_with('#') && key == "name" {
            out.push_str(&format!("name = {}\n", crate::write::quoted(name)));
            continue;
        }
        if !in_tables && !t.starts_with('#') && key == "description" {
            out.push_str(&format!(
                "description = {}\n",
                crate::write::quoted(description)
            ));
            had_description = true;
            continue;
        }
        if in_tables && !had_description {
            out.push_str(&format!(
                "description = {}\n",
                crate::write::quoted(description)
            ));
            had_description = true;
        }
        out.push_str(line);
        out.push('\n');
    }
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::BUILTIN_PLATFORMS;

    #[test]
    fn a_whole_file_comes_back_unchanged() {
        let text = whole_platform_text("husky").unwrap();
        assert_eq!(
            text,
            BUILTIN_PLATFORMS
                .iter()
                .find(|(n, _)| *n == "husky")
                .unwrap()
                .1
        );
    }

    #[test]
    fn a_payload_file_gets_its_bases_sections_and_keeps_its_name_and_payloads() {
        let text = whole_platform_text("husky-mast").unwrap();
        let raw: RawPlatformFile = parse_toml("t", &text).unwrap();
        assert!(raw.base.is_none() && raw.kinematics.is_some() && raw.error_bounds.is_some());
        assert_eq!(raw.name, "husky-mast");
        assert_eq!(raw.payload.len(), 1);
        assert_eq!(raw.payload[0].name, "mast");
        // The mast's own header comments come first.
        assert!(
            text.starts_with("# Clearpath Husky A200 with a 1 m sensor mast"),
            "{text}"
        );
        // whole_platform_text itself checks it loads as the same platform.
    }

    #[test]
    fn a_relative_base_resolves_against_the_files_folder() {
        let dir = std::env::temp_dir().join(format!("rollguard-whole-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        let base = BUILTIN_PLATFORMS
            .iter()
            .find(|(n, _)| *n == "jackal")
            .unwrap()
            .1;
        std::fs::write(dir.join("sub/my-jackal.toml"), base).unwrap();
        let top = "# a box on my Jackal\nname = \"boxed\"\nbase = \"sub/my-jackal.toml\"\n\n[[payload]]\nname = \"box\"\nmass_kg = 2.0\ncg_m = [0.0, 0.0, 0.3]\n";
        let path = dir.join("boxed.toml");
        std::fs::write(&path, top).unwrap();
        let text = whole_platform_text(path.to_str().unwrap()).unwrap();
        let whole = parse_platform("t", &text).unwrap();
        assert_eq!(whole.name, "boxed");
        assert_eq!(whole.payloads.len(), 1);
        std::fs::remove_dir_all(&dir).ok();
    }
}
