//! The page and its bundle, compiled into the binary: `assets/web/index.html` (written by hand)
//! and `app.js`, `app.css` (bundled from `web/` by `make web`, committed), so that building
//! bondsim never needs Node.

/// The asset at `path` (a URL path): its bytes and content type.
pub fn get(path: &str) -> Option<(&'static [u8], &'static str)> {
    Some(match path {
        "/" | "/index.html" => (
            include_bytes!("../../assets/web/index.html"),
            "text/html; charset=utf-8",
        ),
        "/app.js" => (
            include_bytes!("../../assets/web/app.js"),
            "text/javascript; charset=utf-8",
        ),
        "/app.css" => (
            include_bytes!("../../assets/web/app.css"),
            "text/css; charset=utf-8",
        ),
        _ => return None,
    })
}
