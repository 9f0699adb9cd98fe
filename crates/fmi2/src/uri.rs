//! `fmuResourceLocation`: a `file:` URI of the FMU's `resources` directory.

use std::path::PathBuf;

/// Decodes a `file:` URI into a path: `file:/p`, `file://p`, `file:///p` and
/// `file://localhost/p` (any case of `file` and `localhost`), percent-encoded, with or without a
/// trailing slash. A plain absolute path is accepted as it is.
pub fn resource_dir_from_uri(uri: &str) -> Result<PathBuf, String> {
    let path = if uri.starts_with('/') {
        uri
    } else {
        let rest = uri
            .get(..5)
            .filter(|scheme| scheme.eq_ignore_ascii_case("file:"))
            .map(|_| &uri[5..])
            .ok_or_else(|| format!("{uri:?} is not a file: URI"))?;
        let rest = match rest.get(..12) {
            Some(host) if host.eq_ignore_ascii_case("//localhost/") => &rest[11..],
            _ => rest,
        };
        let trimmed = rest.trim_start_matches('/');
        if trimmed.len() == rest.len() {
            return Err(format!("{uri:?} is not an absolute file: URI"));
        }
        &rest[rest.len() - trimmed.len() - 1..]
    };
    let decoded = percent_decode(path).map_err(|e| format!("{uri:?}: {e}"))?;
    let decoded = match decoded.trim_end_matches('/') {
        "" => "/".to_owned(),
        trimmed => trimmed.to_owned(),
    };
    Ok(PathBuf::from(decoded))
}

fn percent_decode(s: &str) -> Result<String, String> {
    let mut bytes = Vec::with_capacity(s.len());
    let mut rest = s.as_bytes();
    while let Some((&b, tail)) = rest.split_first() {
        if b == b'%' {
            let hex = tail.get(..2).and_then(|h| std::str::from_utf8(h).ok());
            let byte = hex
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or("invalid percent escape")?;
            bytes.push(byte);
            rest = &tail[2..];
        } else {
            bytes.push(b);
            rest = tail;
        }
    }
    String::from_utf8(bytes).map_err(|_| "the decoded path is not UTF-8".to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(uri: &str) -> String {
        resource_dir_from_uri(uri)
            .unwrap()
            .to_str()
            .unwrap()
            .to_owned()
    }

    #[test]
    fn one_to_three_slashes_localhost_and_trailing_slash() {
        for uri in [
            "file:/tmp/fmu/resources",
            "file://tmp/fmu/resources",
            "file:///tmp/fmu/resources",
            "file:///tmp/fmu/resources/",
            "FILE:///tmp/fmu/resources//",
            "file://localhost/tmp/fmu/resources",
            "file://LocalHost/tmp/fmu/resources/",
            "/tmp/fmu/resources/",
        ] {
            assert_eq!(dir(uri), "/tmp/fmu/resources", "{uri}");
        }
        assert_eq!(dir("file:///"), "/");
    }

    #[test]
    fn percent_encoding_is_decoded() {
        assert_eq!(
            dir("file:///tmp/my%20fmu/res%C3%A9s%2f"),
            "/tmp/my fmu/resés"
        );
        assert_eq!(dir("file:///tmp/100%25"), "/tmp/100%");
    }

    #[test]
    fn other_uris_are_errors() {
        for uri in [
            "http://example.org/r",
            "file:relative/dir",
            "",
            "relative",
            "file:///tmp/%zz",
            "file:///tmp/%4",
            "file:///%ff",
        ] {
            assert!(resource_dir_from_uri(uri).is_err(), "{uri}");
        }
    }
}
