//! Name remapping, `--ros-args -r from:=to`, by rcl's rules: both sides are expanded against
//! the node's namespace (a relative name `a/b` is `<ns>/a/b`, `~` is the node's own
//! `<ns>/<node>`), a rule `node:from:=to` applies only to the node of that name, and the first
//! rule whose `from` is a name is the one that renames it. Topics, services and actions share
//! the rules, as in rcl.

use std::fmt;

/// One `-r [node:]from:=to` as given.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rule {
    /// The node it is for (`None`: every node).
    pub node: Option<String>,
    pub from: String,
    pub to: String,
}

impl fmt::Display for Rule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(n) = &self.node {
            write!(f, "{n}:")?;
        }
        write!(f, "{}:={}", self.from, self.to)
    }
}

/// A rule that cannot be used, and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("--ros-args: remap rule `{rule}`: {why}")]
pub struct RemapError {
    pub rule: String,
    pub why: String,
}

/// The rules that apply to one node, both sides absolute.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Remaps {
    rules: Vec<(String, String)>,
}

impl Remaps {
    /// The rules of `rules` for the node `node` in the namespace `ns` (absolute), expanded.
    /// Every rule is checked, those for other nodes too.
    pub fn resolve(rules: &[Rule], ns: &str, node: &str) -> Result<Remaps, RemapError> {
        let mut out = Remaps::default();
        for r in rules {
            let bad = |side: &str, why: String| RemapError {
                rule: r.to_string(),
                why: format!("`{side}` {why}"),
            };
            let from = expand(&r.from, ns, node).map_err(|why| bad(&r.from, why))?;
            let to = expand(&r.to, ns, node).map_err(|why| bad(&r.to, why))?;
            if r.node.as_deref().is_none_or(|n| n == node) {
                out.rules.push((from, to));
            }
        }
        Ok(out)
    }

    /// What `name` (absolute) is called under the rules: the first matching rule's `to`, else
    /// `name` itself.
    pub fn apply(&self, name: &str) -> String {
        self.rules
            .iter()
            .find(|(from, _)| from == name)
            .map_or(name, |(_, to)| to)
            .to_string()
    }

    pub fn is_empty(&self) -> bool {
        self.rules.is_empty()
    }

    /// One `from:=to` line per rule (a recording's `remaps` metadata).
    pub fn to_lines(&self) -> String {
        self.rules
            .iter()
            .map(|(f, t)| format!("{f}:={t}\n"))
            .collect()
    }

    /// The rules of [`Remaps::to_lines`]; `None` if a line is not `from:=to` of absolute names.
    pub fn from_lines(text: &str) -> Option<Remaps> {
        let rules = text
            .lines()
            .map(|l| {
                let (f, t) = l.split_once(":=")?;
                let ok = |n: &str| check(n).is_ok() && n.starts_with('/');
                (ok(f) && ok(t)).then(|| (f.to_string(), t.to_string()))
            })
            .collect::<Option<_>>()?;
        Some(Remaps { rules })
    }
}

/// `name` in absolute form for the node `node` in `ns`, or why it is not a name.
pub fn expand(name: &str, ns: &str, node: &str) -> Result<String, String> {
    check(name)?;
    let ns = ns.trim_end_matches('/');
    Ok(if let Some(rest) = name.strip_prefix('~') {
        format!("{ns}/{node}{rest}")
    } else if name.starts_with('/') {
        name.to_string()
    } else {
        format!("{ns}/{name}")
    })
}

/// rcl's rules for a topic or service name (`rcl_validate_topic_name`, without substitutions).
fn check(name: &str) -> Result<(), String> {
    if name.is_empty() {
        return Err("is empty".into());
    }
    if name.len() > 1 && name.ends_with('/') {
        return Err("ends with '/'".into());
    }
    if let Some(c) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '_' | '/' | '~')))
    {
        return Err(format!(
            "holds {c:?} (names are letters, digits, '_' and '/', with '~' first)"
        ));
    }
    if name[1..].contains('~')
        || (name.starts_with('~') && !matches!(name.get(1..2), None | Some("/")))
    {
        return Err("has '~' other than as its first character, followed by '/'".into());
    }
    if name.contains("//") {
        return Err("has an empty token ('//')".into());
    }
    let tokens = name.trim_start_matches(['~', '/']).split('/');
    if let Some(t) = tokens
        .filter(|t| !t.is_empty())
        .find(|t| t.starts_with(|c: char| c.is_ascii_digit()))
    {
        return Err(format!("has a token that starts with a digit (`{t}`)"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rule(node: Option<&str>, from: &str, to: &str) -> Rule {
        Rule {
            node: node.map(str::to_string),
            from: from.into(),
            to: to.into(),
        }
    }

    #[test]
    fn names_expand_as_rcl_expands_them() {
        assert_eq!(expand("pose", "/quad", "quadsim").unwrap(), "/quad/pose");
        assert_eq!(expand("a/b", "/", "quadsim").unwrap(), "/a/b");
        assert_eq!(expand("/tf", "/quad", "quadsim").unwrap(), "/tf");
        assert_eq!(expand("~", "/quad", "quadsim").unwrap(), "/quad/quadsim");
        assert_eq!(
            expand("~/reset", "/quad", "quadsim").unwrap(),
            "/quad/quadsim/reset"
        );
        assert_eq!(expand("~/step", "/", "sim").unwrap(), "/sim/step");
    }

    #[test]
    fn bad_names_say_what_is_wrong() {
        for (name, why) in [
            ("", "empty"),
            ("/a/", "ends with '/'"),
            ("a b", "' '"),
            ("a-b", "'-'"),
            ("a~", "'~'"),
            ("~x", "'~'"),
            ("/a//b", "'//'"),
            ("/a/9b", "`9b`"),
            ("3d", "`3d`"),
        ] {
            let e = expand(name, "/quad", "quadsim").unwrap_err();
            assert!(e.contains(why), "{name:?}: {e}");
        }
    }

    #[test]
    fn the_first_matching_rule_for_this_node_wins() {
        let rules = [
            rule(Some("other"), "pose", "/nope"),
            rule(None, "pose", "/x/pose"),
            rule(None, "/quad/pose", "/y/pose"),
            rule(Some("quadsim"), "~/reset", "/reset_all"),
            rule(None, "imu", "sensors/imu"),
        ];
        let r = Remaps::resolve(&rules, "/quad", "quadsim").unwrap();
        assert_eq!(r.apply("/quad/pose"), "/x/pose");
        assert_eq!(r.apply("/quad/quadsim/reset"), "/reset_all");
        assert_eq!(r.apply("/quad/imu"), "/quad/sensors/imu");
        assert_eq!(r.apply("/quad/twist"), "/quad/twist");
        // The rule for `other` is not one of quadsim's.
        assert_eq!(r.rules.len(), 4);
        let back = Remaps::from_lines(&r.to_lines()).unwrap();
        assert_eq!(back, r);
        assert_eq!(Remaps::from_lines("pose:=/x"), None);
    }

    #[test]
    fn a_bad_rule_is_named_even_for_another_node() {
        let e =
            Remaps::resolve(&[rule(Some("other"), "pose", "x y")], "/quad", "quadsim").unwrap_err();
        assert_eq!(
            e.to_string(),
            "--ros-args: remap rule `other:pose:=x y`: `x y` holds ' ' (names are letters, digits, '_' and '/', with '~' first)"
        );
    }
}
