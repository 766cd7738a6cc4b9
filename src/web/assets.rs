//! The page (web/) and the three.js files it imports, embedded in the binary.

/// A file the server answers with.
pub struct Asset {
    pub body: &'static [u8],
    pub mime: &'static str,
}

const HTML: &str = "text/html; charset=utf-8";
const JS: &str = "text/javascript; charset=utf-8";
const CSS: &str = "text/css; charset=utf-8";

macro_rules! three {
    ($f:literal) => {
        (
            concat!("/vendor/three/", $f),
            include_bytes!(concat!(env!("OUT_DIR"), "/three/", $f)).as_slice(),
        )
    };
}

/// The three.js files (build.rs copies them from web/node_modules; empty when npm was missing).
const THREE: [(&str, &[u8]); 5] = [
    three!("build/three.module.js"),
    three!("build/three.core.js"),
    three!("examples/jsm/controls/OrbitControls.js"),
    three!("examples/jsm/controls/TransformControls.js"),
    three!("examples/jsm/renderers/CSS2DRenderer.js"),
];

/// Why a three.js file is missing, for the page and the server's answer.
pub const THREE_MISSING: &str = "three.js is not installed for the browser view: run `npm ci` in web/ (it needs Node.js and npm), then rebuild";

/// What a URL path serves: `Ok(asset)`, `Err(None)` for nothing there,
/// `Err(Some(reason))` for a file this build lacks.
pub fn find(path: &str) -> Result<Asset, Option<&'static str>> {
    let page = |body: &'static str, mime| {
        Ok(Asset {
            body: body.as_bytes(),
            mime,
        })
    };
    match path {
        "/" | "/index.html" => page(include_str!("../../web/index.html"), HTML),
        "/main.js" => page(include_str!("../../web/main.js"), JS),
        "/style.css" => page(include_str!("../../web/style.css"), CSS),
        _ => match THREE.iter().find(|(p, _)| *p == path) {
            Some((_, &[])) => Err(Some(THREE_MISSING)),
            Some((_, body)) => Ok(Asset { body, mime: JS }),
            None => Err(None),
        },
    }
}

/// Whether this build has three.js (the page can be drawn).
pub fn has_three() -> bool {
    THREE.iter().all(|(_, body)| !body.is_empty())
}
