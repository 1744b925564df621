//! `docs/configuration.md` is generated from the configuration's doc comments and defaults,
//! so that it cannot drift from the code: this test fails when the file differs from what
//! the code gives, and `UPDATE_DOCS=1 cargo test -p prism-topomap --test configuration_doc`
//! rewrites it.

use prism_topomap::Config;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// The sources that define the configuration's sections.
const SOURCES: [&str; 2] = [
    include_str!("../src/config.rs"),
    include_str!("../src/clock.rs"),
];

/// A documented field of a struct: its name and its doc comment.
struct Field {
    name: String,
    doc: String,
}

/// A struct's doc comment and fields, parsed from its source.
struct Section {
    doc: String,
    fields: Vec<Field>,
}

/// Every `pub struct NAME { … }` of `source`, with the doc comments of it and its fields.
fn parse_structs(source: &str, structs: &mut BTreeMap<String, Section>) {
    let mut doc: Vec<&str> = Vec::new();
    let mut current: Option<(String, Section)> = None;
    for line in source.lines().map(str::trim) {
        if let Some(text) = line.strip_prefix("///") {
            doc.push(text.trim());
            continue;
        }
        if line.starts_with("#[") {
            continue;
        }
        if let Some(rest) = line.strip_prefix("pub struct ") {
            let name = rest.split([' ', '{', '(']).next().unwrap_or_default();
            if rest.trim_end().ends_with('{') {
                let section = Section {
                    doc: doc.join(" "),
                    fields: Vec::new(),
                };
                current = Some((name.to_string(), section));
            }
        } else if line == "}" {
            if let Some((name, section)) = current.take() {
                structs.insert(name, section);
            }
        } else if let (Some(rest), Some((_, section))) =
            (line.strip_prefix("pub "), current.as_mut())
            && let Some((name, _)) = rest.split_once(':')
        {
            section.fields.push(Field {
                name: name.trim().to_string(),
                doc: doc.join(" "),
            });
        }
        doc.clear();
    }
}

/// The field types of `Config`, by section name (`grid` → `GridConfig`).
fn section_types(structs: &BTreeMap<String, Section>) -> Vec<(String, String, String)> {
    let source = SOURCES[0];
    let start = source
        .find("pub struct Config {")
        .expect("Config is defined");
    let body = &source[start
        ..source[start..]
            .find("\n}")
            .map_or(source.len(), |e| start + e)];
    let config = &structs["Config"];
    config
        .fields
        .iter()
        .map(|field| {
            let declaration = body
                .lines()
                .find(|l| l.trim().starts_with(&format!("pub {}:", field.name)))
                .expect("field declared");
            let type_name = declaration
                .split(':')
                .nth(1)
                .unwrap_or_default()
                .trim()
                .trim_end_matches(',')
                .to_string();
            (field.name.clone(), type_name, field.doc.clone())
        })
        .collect()
}

fn cell(text: &str) -> String {
    text.replace('|', "\\|")
}

/// The reference as Markdown.
fn generate() -> String {
    let mut structs = BTreeMap::new();
    for source in SOURCES {
        parse_structs(source, &mut structs);
    }
    let defaults: toml::Table = toml::from_str(&Config::default().to_toml()).unwrap();
    let allowed = prism_topomap::config_check::allowed_ranges();
    let mut text = String::from(
        "# Configuration reference\n\n\
         Generated from the doc comments and defaults of `crates/prism-topomap/src/config.rs` and\n\
         `clock.rs` by `UPDATE_DOCS=1 cargo test -p prism-topomap --test configuration_doc`; that\n\
         test fails whenever this file is out of date. Do not edit it by hand.\n\n\
         `prism-topomap dump-config > my.toml` writes every key with its default; edit what you\n\
         need (keys left out keep their defaults) and pass `--config my.toml` to any command.\n\
         A key that is not known is refused with the closest known name, and a value out of\n\
         its range with the allowed range.\n",
    );
    for (section, type_name, doc) in section_types(&structs) {
        let Some(fields) = structs.get(&type_name) else {
            panic!("no struct {type_name} for section {section}");
        };
        let table = defaults
            .get(&section)
            .and_then(|v| v.as_table())
            .unwrap_or_else(|| panic!("no defaults for [{section}]"));
        text += &format!("\n## `[{section}]`\n\n{doc}");
        if !fields.doc.is_empty() && fields.doc != doc {
            text += &format!(" {}", fields.doc);
        }
        text += "\n\n| key | default | allowed | meaning |\n|---|---|---|---|\n";
        for field in &fields.fields {
            let default = table
                .get(&field.name)
                .map_or_else(|| "–".to_string(), |v| v.to_string());
            let key = format!("{section}.{}", field.name);
            let allowed = allowed
                .iter()
                .find(|(k, _)| *k == key)
                .map_or("any value of its type", |(_, a)| *a);
            text += &format!(
                "| `{}` | `{}` | {} | {} |\n",
                field.name,
                cell(&default),
                allowed,
                cell(&field.doc)
            );
        }
    }
    text
}

#[test]
fn configuration_reference_is_up_to_date() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../docs/configuration.md");
    let generated = generate();
    if std::env::var("UPDATE_DOCS").is_ok_and(|v| v == "1") {
        std::fs::write(&path, &generated).unwrap();
        return;
    }
    let written = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        written == generated,
        "{} is out of date: run `UPDATE_DOCS=1 cargo test -p prism-topomap --test configuration_doc`",
        path.display()
    );
}

#[test]
fn every_key_of_every_section_is_documented() {
    let mut structs = BTreeMap::new();
    for source in SOURCES {
        parse_structs(source, &mut structs);
    }
    let defaults: toml::Table = toml::from_str(&Config::default().to_toml()).unwrap();
    for (section, type_name, _) in section_types(&structs) {
        let documented: Vec<&str> = structs[&type_name]
            .fields
            .iter()
            .filter(|f| !f.doc.is_empty())
            .map(|f| f.name.as_str())
            .collect();
        for key in defaults[&section].as_table().unwrap().keys() {
            assert!(
                documented.contains(&key.as_str()),
                "[{section}] {key} has no doc comment"
            );
        }
    }
}
