//! Where a JSON file is wrong: serde_json's message with the path of the field it is about
//! (`labels[0].gesture[5]: invalid type: string "x", expected usize at line 812 column 9`), found by
//! [`serde_path_to_error`] while the document is read.
//!
//! A file kept *inside* another (an HMM in the analysis model, [`embedded`]) is read from a value after
//! its enclosing field has been read whole, so serde_json would give the enclosing field's end as the
//! position. Its error is marked instead, and the enclosing reader joins the two paths and leaves the
//! position out: `prosody.model.model.emissions.means[3]: invalid type: string "x", expected f64`.

use serde::de::DeserializeOwned;

/// Starts the message of an error raised inside an embedded file (see the module docs); never shown.
const EMBEDDED: &str = "\u{1}embedded\u{1}";

/// Reads `T` from JSON text; the error names the field.
pub fn from_str<T: DeserializeOwned>(text: &str) -> Result<T, String> {
    let mut de = serde_json::Deserializer::from_str(text);
    let value = serde_path_to_error::deserialize(&mut de).map_err(|e| describe(&e))?;
    de.end().map_err(|e| e.to_string())?;
    Ok(value)
}

/// Reads `T` from a JSON value; the error names the field (a value has no line numbers).
pub fn from_value<T: DeserializeOwned>(value: serde_json::Value) -> Result<T, String> {
    serde_path_to_error::deserialize(value).map_err(|e| describe(&e))
}

/// Marks the error of a file read from inside another file's field. `message` starts with the
/// embedded file's own path when it has one (`model.emissions.means[3]: …`), which the enclosing
/// path then continues.
pub fn embedded(message: &str) -> String {
    format!("{EMBEDDED}{message}")
}

fn describe(e: &serde_path_to_error::Error<serde_json::Error>) -> String {
    let path = e.path().to_string();
    let inner = e.inner();
    let message = inner.to_string();
    let at_root = path == "." || path.is_empty();
    let Some(rest) = message.strip_prefix(EMBEDDED) else {
        return if at_root {
            message
        } else {
            format!("{path}: {message}")
        };
    };
    // serde_json appends the enclosing reader's position: the end of the embedded value.
    let rest = if inner.line() > 0 {
        let at = format!(" at line {} column {}", inner.line(), inner.column());
        rest.strip_suffix(&at).unwrap_or(rest)
    } else {
        rest
    };
    if at_root {
        rest.to_owned()
    } else {
        under(&path, rest)
    }
}

/// `message` placed under the field `parent`: a message that starts with its own path
/// (`emissions.means[3]: …`, `[2].model: …`) continues `parent`'s, any other follows it.
pub fn under(parent: &str, message: &str) -> String {
    let own_path = message
        .split_once(": ")
        .map(|(p, _)| p)
        .filter(|p| !p.is_empty() && !p.contains(' '));
    match own_path {
        Some(p) if p.starts_with('[') => format!("{parent}{message}"),
        Some(_) => format!("{parent}.{message}"),
        None => format!("{parent}: {message}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[allow(dead_code)]
    struct Inner {
        values: Vec<f64>,
    }

    #[derive(Debug, serde::Deserialize)]
    #[allow(dead_code)]
    struct Outer {
        name: String,
        inner: Vec<Inner>,
    }

    /// An outer document whose `nested` field is an embedded file, read from its value.
    #[derive(Debug, serde::Deserialize)]
    #[allow(dead_code)]
    struct Holder {
        #[serde(deserialize_with = "nested")]
        nested: Inner,
    }

    fn nested<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Inner, D::Error> {
        use serde::Deserialize;
        let value = serde_json::Value::deserialize(d)?;
        from_value::<Inner>(value).map_err(|m| serde::de::Error::custom(embedded(&m)))
    }

    #[test]
    fn the_error_names_the_field_and_keeps_the_position() {
        let text = "{\n  \"name\": \"a\",\n  \"inner\": [\n    {\"values\": [1.0]},\n    {\"values\": [2.0, \"x\"]}\n  ]\n}";
        let e = from_str::<Outer>(text).unwrap_err();
        // Line 5 is `    {"values": [2.0, "x"]}`: the string "x" ends in column 24.
        assert_eq!(
            e,
            "inner[1].values[1]: invalid type: string \"x\", expected f64 at line 5 column 24"
        );
        // At the root there is no path to give.
        let e = from_str::<Outer>("3").unwrap_err();
        assert_eq!(
            e,
            "invalid type: integer `3`, expected struct Outer at line 1 column 1"
        );
        // Trailing text after the document (26 characters, a space, then `x` in column 28).
        let e = from_str::<Outer>("{\"name\": \"a\", \"inner\": []} x").unwrap_err();
        assert!(e.contains("trailing characters at line 1 column 28"), "{e}");
        assert!(from_str::<Outer>("{\"name\": \"a\", \"inner\": []}").is_ok());
    }

    #[test]
    fn an_embedded_file_continues_the_path_without_the_enclosing_position() {
        let text = "{\n  \"nested\": {\n    \"values\": [1.0, true]\n  }\n}";
        let e = from_str::<Holder>(text).unwrap_err();
        assert_eq!(
            e,
            "nested.values[1]: invalid type: boolean `true`, expected f64"
        );
        // An embedded message without a path of its own follows the enclosing path.
        let e = from_str::<Holder>("{\"nested\": 3}").unwrap_err();
        assert_eq!(
            e,
            "nested: invalid type: integer `3`, expected struct Inner"
        );
    }

    #[test]
    fn a_message_continues_or_follows_the_parent_path() {
        assert_eq!(under("a.b", "c[1]: bad"), "a.b.c[1]: bad");
        assert_eq!(under("a.b", "[2].model: bad"), "a.b[2].model: bad");
        assert_eq!(under("a.b", "invalid type: x"), "a.b: invalid type: x");
        assert_eq!(under("a.b", "missing field `m`"), "a.b: missing field `m`");
    }
}
