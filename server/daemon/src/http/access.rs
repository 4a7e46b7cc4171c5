//! Who may open the viewer's WebSocket. Browsers do not hold WebSockets
//! to the same-origin policy: any page the operator opens, on any site,
//! may open `ws://127.0.0.1:PORT/ws`. So the upgrade is refused unless
//! its `Origin` is the viewer's own (the addresses it is served at) or one
//! the configuration lists (`http_origins`); a request without an
//! `Origin` (not a browser) must name one as well. And the master role
//! always needs a token: the configured one, or one drawn from the OS's
//! generator at start and printed once in the master page's URL, as
//! Jupyter does. Observers need the configured token when there is one,
//! and on a viewer bound beyond loopback the drawn one otherwise.

use std::collections::BTreeSet;
use std::net::SocketAddr;

/// The origins a page may connect from, in the form browsers send them
/// (`scheme://host[:port]`, lowercase, the default port left out).
#[derive(Debug, Clone)]
pub struct AllowedOrigins {
    origins: BTreeSet<String>,
}

impl AllowedOrigins {
    /// The viewer's own origins at `at`, and `extra` from the configuration
    /// (already checked by [`check_origin`]). A viewer on loopback or on
    /// every interface is its own at 127.0.0.1, localhost and [::1]; one on
    /// a given address, at that address.
    pub fn for_listener(at: SocketAddr, extra: &[String]) -> AllowedOrigins {
        let port = at.port();
        let mut hosts: Vec<String> = Vec::new();
        let ip = at.ip();
        if ip.is_loopback() || ip.is_unspecified() {
            hosts.extend(["127.0.0.1", "localhost", "[::1]"].map(String::from));
        }
        if !ip.is_loopback() && !ip.is_unspecified() {
            hosts.push(match ip {
                std::net::IpAddr::V4(v4) => v4.to_string(),
                std::net::IpAddr::V6(v6) => format!("[{v6}]"),
            });
        }
        let mut origins: BTreeSet<String> = hosts
            .iter()
            .map(|h| normalise(&format!("http://{h}:{port}")))
            .collect();
        origins.extend(extra.iter().map(|o| normalise(o)));
        AllowedOrigins { origins }
    }

    /// Whether a request with this `Origin` header (if any) may open the
    /// WebSocket; the refusal says what was given and what is accepted.
    pub fn admit(&self, origin: Option<&str>) -> Result<(), String> {
        let Some(given) = origin else {
            return Err(format!(
                "the WebSocket request has no Origin header; expected one of {}",
                self.listed()
            ));
        };
        if self.origins.contains(&normalise(given)) {
            Ok(())
        } else {
            Err(format!(
                "Origin {given:?} is not this viewer's; expected one of {} \
                 (add others to http_origins in the daemon configuration)",
                self.listed()
            ))
        }
    }

    fn listed(&self) -> String {
        self.origins
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// An origin as browsers serialise it: lowercase, no trailing slash, no
/// default port (80 for http, 443 for https).
fn normalise(origin: &str) -> String {
    let o = origin.trim().trim_end_matches('/').to_ascii_lowercase();
    o.strip_suffix(":80")
        .filter(|rest| rest.starts_with("http://"))
        .or_else(|| {
            o.strip_suffix(":443")
                .filter(|rest| rest.starts_with("https://"))
        })
        .map(str::to_string)
        .unwrap_or(o)
}

/// One `http_origins` entry: `http://` or `https://`, a host, an optional
/// port, nothing after it.
pub fn check_origin(origin: &str) -> Result<(), String> {
    let rest = origin
        .strip_prefix("http://")
        .or_else(|| origin.strip_prefix("https://"))
        .ok_or_else(|| {
            format!("http_origins: {origin:?}: expected http://HOST[:PORT] or https://HOST[:PORT]")
        })?;
    let host_ok = !rest.is_empty()
        && !rest.contains('/')
        && rest
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-.:[]".contains(c));
    if host_ok {
        Ok(())
    } else {
        Err(format!(
            "http_origins: {origin:?}: expected a host and optional port after the scheme, \
             with no path (as a browser's Origin header: http://HOST[:PORT])"
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_loopback_viewer_is_its_own_origin_and_no_other() {
        let a = AllowedOrigins::for_listener("127.0.0.1:8080".parse().unwrap(), &[]);
        for own in [
            "http://127.0.0.1:8080",
            "http://localhost:8080",
            "HTTP://LocalHost:8080/",
            "http://[::1]:8080",
        ] {
            assert!(a.admit(Some(own)).is_ok(), "{own}");
        }
        for foreign in [
            "http://evil.example",
            "http://127.0.0.1:8081",
            "https://127.0.0.1:8080",
            "http://127.0.0.1:8080.evil.example",
            "null",
        ] {
            let e = a.admit(Some(foreign)).unwrap_err();
            assert!(e.contains(foreign) && e.contains("http_origins"), "{e}");
        }
        assert!(a.admit(None).unwrap_err().contains("no Origin"));
    }

    #[test]
    fn listed_origins_are_admitted_in_the_browsers_form() {
        let extra = vec!["https://console.or.example".to_string()];
        let a = AllowedOrigins::for_listener("10.0.0.5:80".parse().unwrap(), &extra);
        // Port 80 is left out of an http Origin, 443 of an https one.
        assert!(a.admit(Some("http://10.0.0.5")).is_ok());
        assert!(a.admit(Some("https://console.or.example:443")).is_ok());
        assert!(a.admit(Some("http://127.0.0.1")).is_err());
    }

    #[test]
    fn configured_origins_are_checked() {
        assert!(check_origin("http://host.example:8080").is_ok());
        assert!(check_origin("https://[::1]:9000").is_ok());
        for bad in [
            "host.example",
            "http://",
            "http://h/path",
            "ws://h",
            "http://h?x",
        ] {
            assert!(check_origin(bad).is_err(), "{bad}");
        }
    }
}
