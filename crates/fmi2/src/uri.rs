//! `fmuResourceLocation`: a `file:` URI (RFC 8089) of the FMU's `resources` directory, decoded
//! into a path of the platform the FMU runs on.
//!
//! On Windows a URI names a drive (`file:///C:/models/resources`) or a UNC share
//! (`file://server/share/resources`, `file:////server/share/resources`); on other platforms a
//! path from the root. The decoding is one pure function of the URI and the platform's
//! conventions, so the Windows forms are tested on every platform.

use std::path::PathBuf;

/// The path conventions a URI is decoded for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Platform {
    /// `/` separated, absolute from `/`.
    Unix,
    /// `\` separated; a drive (`C:\`), a UNC share (`\\server\share`), or the current drive's root.
    Windows,
}

impl Platform {
    /// The platform this library was compiled for.
    const NATIVE: Platform = if cfg!(windows) {
        Platform::Windows
    } else {
        Platform::Unix
    };

    fn separator(self) -> char {
        match self {
            Platform::Unix => '/',
            Platform::Windows => '\\',
        }
    }
}

/// Decodes a `file:` URI into a path of this platform: `file:/p`, `file://p`, `file:///p` and
/// `file://localhost/p` (any case of `file` and `localhost`), percent-encoded, with or without a
/// trailing slash. On Windows also drives (`file:///C:/p`, `file:/C:/p`, `file:C:/p`,
/// `file://C:/p`, `C|` for `C:`) and UNC shares (`file://server/share/p`,
/// `file:////server/share/p`). A plain absolute path is accepted as it is (not percent-decoded):
/// `/p`, and on Windows `C:\p`, `C:/p` or `\\server\share\p`.
pub fn resource_dir_from_uri(uri: &str) -> Result<PathBuf, String> {
    decode(uri, Platform::NATIVE).map(PathBuf::from)
}

/// [`resource_dir_from_uri`] for the conventions of `platform`.
fn decode(uri: &str, platform: Platform) -> Result<String, String> {
    if is_plain_absolute_path(uri, platform) {
        let path = match platform {
            Platform::Unix => uri.to_owned(),
            Platform::Windows => uri.replace('/', "\\"),
        };
        return Ok(trim_trailing_separators(path, platform));
    }
    let rest = uri
        .get(..5)
        .filter(|scheme| scheme.eq_ignore_ascii_case("file:"))
        .map(|_| &uri[5..])
        .ok_or_else(|| format!("{uri:?} is not a file: URI"))?;
    let (host, path) = match rest.strip_prefix("//") {
        // `file://host/path`; the host is empty in `file:///path`.
        Some(authority_and_path) => match authority_and_path.find('/') {
            Some(i) => authority_and_path.split_at(i),
            None => (authority_and_path, ""),
        },
        None => ("", rest),
    };
    let decoded = |s: &str| {
        let text = percent_decode(s).map_err(|e| format!("{uri:?}: {e}"))?;
        if text.contains('\0') {
            return Err(format!(
                "{uri:?}: the decoded path contains a NUL character"
            ));
        }
        Ok(text)
    };
    let (host, path) = (decoded(host)?, decoded(path)?);
    let host = if host.eq_ignore_ascii_case("localhost") {
        ""
    } else {
        host.as_str()
    };
    let joined = match platform {
        Platform::Unix => unix_path(host, &path),
        Platform::Windows => windows_path(host, &path),
    };
    joined
        .map(|p| trim_trailing_separators(p, platform))
        .ok_or_else(|| format!("{uri:?} is not an absolute file: URI"))
}

/// The path of a URI on Unix. A host other than `localhost` is taken as the first folder, as some
/// hosts write `file://tmp/x` for `/tmp/x`.
fn unix_path(host: &str, path: &str) -> Option<String> {
    let path = if host.is_empty() {
        path.to_owned()
    } else {
        format!("/{host}{path}")
    };
    let from_root = path.trim_start_matches('/');
    (from_root.len() < path.len()).then(|| format!("/{from_root}"))
}

/// The path of a URI on Windows: a drive, a UNC share, or a folder from the current drive's root.
fn windows_path(host: &str, path: &str) -> Option<String> {
    let backslashed = |s: &str| s.replace('/', "\\");
    if !host.is_empty() {
        return Some(match drive(host) {
            // `file://C:/x`: a drive letter where the host should be.
            Some(letter) => format!("{letter}:{}", backslashed(path)),
            None => format!("\\\\{host}{}", backslashed(path)),
        });
    }
    let from_root = path.trim_start_matches('/');
    let slashes = path.len() - from_root.len();
    if let Some(letter) = from_root.get(..2).and_then(drive) {
        let after = &from_root[2..];
        if after.is_empty() || after.starts_with('/') {
            return Some(format!("{letter}:{}", backslashed(after)));
        }
    }
    match slashes {
        0 => None,
        // `file:///x`: a folder from the root of the current drive.
        1 => Some(backslashed(path)),
        // `file:////server/share/x` (RFC 8089 appendix E.3.2).
        _ => Some(format!("\\\\{}", backslashed(from_root))),
    }
}

/// The letter of a drive written `C:` or `C|`.
fn drive(s: &str) -> Option<char> {
    match s.as_bytes() {
        [letter, b':' | b'|'] if letter.is_ascii_alphabetic() => Some(*letter as char),
        _ => None,
    }
}

fn is_plain_absolute_path(s: &str, platform: Platform) -> bool {
    match platform {
        Platform::Unix => s.starts_with('/'),
        Platform::Windows => {
            let b = s.as_bytes();
            s.starts_with("\\\\")
                || (b.len() >= 3
                    && b[0].is_ascii_alphabetic()
                    && b[1] == b':'
                    && matches!(b[2], b'\\' | b'/'))
        }
    }
}

/// Removes trailing separators, keeping a root (`/`, `\`, `C:\`) whole.
fn trim_trailing_separators(path: String, platform: Platform) -> String {
    let sep = platform.separator();
    let trimmed = path.trim_end_matches(sep);
    match (platform, trimmed.as_bytes()) {
        (_, []) => sep.to_string(),
        (Platform::Windows, [letter, b':']) if letter.is_ascii_alphabetic() => {
            format!("{trimmed}\\")
        }
        _ => trimmed.to_owned(),
    }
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

    fn unix(uri: &str) -> String {
        decode(uri, Platform::Unix).unwrap_or_else(|e| panic!("{uri}: {e}"))
    }

    fn windows(uri: &str) -> String {
        decode(uri, Platform::Windows).unwrap_or_else(|e| panic!("{uri}: {e}"))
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
            "file:////tmp/fmu/resources",
            "/tmp/fmu/resources/",
        ] {
            assert_eq!(unix(uri), "/tmp/fmu/resources", "{uri}");
        }
        assert_eq!(unix("file:///"), "/");
        assert_eq!(unix("file://localhost/"), "/");
    }

    #[test]
    fn percent_encoding_is_decoded() {
        assert_eq!(
            unix("file:///tmp/my%20fmu/res%C3%A9s%2f"),
            "/tmp/my fmu/resés"
        );
        assert_eq!(unix("file:///tmp/100%25"), "/tmp/100%");
        // A plain path is not a URI: a '%' in it is a '%'.
        assert_eq!(unix("/tmp/100%/r"), "/tmp/100%/r");
    }

    #[test]
    fn windows_drives() {
        for uri in [
            "file:///C:/Program%20Files/My%20Model/resources",
            "file:///C:/Program Files/My Model/resources/",
            "file:/C:/Program%20Files/My%20Model/resources",
            "file:C:/Program%20Files/My%20Model/resources",
            "file://C:/Program%20Files/My%20Model/resources",
            "file://localhost/C:/Program%20Files/My%20Model/resources",
            "FILE:///C|/Program%20Files/My%20Model/resources",
            "file:///C%3A/Program%20Files/My%20Model/resources",
            "C:\\Program Files\\My Model\\resources\\",
            "C:/Program Files/My Model/resources",
        ] {
            assert_eq!(
                windows(uri),
                "C:\\Program Files\\My Model\\resources",
                "{uri}"
            );
        }
        assert_eq!(windows("file:///d:/"), "d:\\");
        assert_eq!(windows("file:///D:"), "D:\\");
        assert_eq!(windows("file:///C:/r%C3%A9s%2Fx/"), "C:\\rés\\x");
        // No drive: the current drive's root.
        assert_eq!(windows("file:///tmp/resources"), "\\tmp\\resources");
        // A folder whose name starts with a letter and a colon-like character is no drive.
        assert_eq!(windows("file:///C:x/resources"), "\\C:x\\resources");
    }

    #[test]
    fn windows_unc_shares() {
        for uri in [
            "file://server/share/My%20Model/resources",
            "file://server/share/My%20Model/resources/",
            "file:////server/share/My%20Model/resources",
            "file://///server/share/My%20Model/resources",
            "\\\\server\\share\\My Model\\resources",
        ] {
            assert_eq!(
                windows(uri),
                "\\\\server\\share\\My Model\\resources",
                "{uri}"
            );
        }
    }

    #[test]
    fn the_native_platform_is_the_compiled_one() {
        let expected = if cfg!(windows) {
            "C:\\models\\resources"
        } else {
            "/C:/models/resources"
        };
        assert_eq!(
            resource_dir_from_uri("file:///C:/models/resources/").unwrap(),
            PathBuf::from(expected)
        );
    }

    #[test]
    fn other_uris_are_errors() {
        for platform in [Platform::Unix, Platform::Windows] {
            for uri in [
                "http://example.org/r",
                "file:relative/dir",
                "file:",
                "",
                "relative",
                "C:relative",
                "file:///tmp/%zz",
                "file:///tmp/%4",
                "file:///%ff",
                "file:///tmp/a%00b",
            ] {
                assert!(decode(uri, platform).is_err(), "{platform:?} {uri}");
            }
        }
        // A drive is no path on Unix.
        assert!(decode("file:C:/x", Platform::Unix).is_err());
        assert!(decode("C:\\x", Platform::Unix).is_err());
    }
}
