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

macro_rules! page_module {
    ($f:literal) => {
        (concat!("/", $f), include_str!(concat!("../../web/", $f)))
    };
}

/// The page's own ES modules (web/*.js; main.js imports the others).
const MODULES: [(&str, &str); 20] = [
    page_module!("camera-views.js"),
    page_module!("colors.js"),
    page_module!("connection.js"),
    page_module!("constants.js"),
    page_module!("dom.js"),
    page_module!("frames.js"),
    page_module!("ground.js"),
    page_module!("lines.js"),
    page_module!("main.js"),
    page_module!("markers.js"),
    page_module!("nodes.js"),
    page_module!("outcome-map.js"),
    page_module!("panels.js"),
    page_module!("probe-panel.js"),
    page_module!("stack-panel.js"),
    page_module!("stack-scene.js"),
    page_module!("state.js"),
    page_module!("task.js"),
    page_module!("view.js"),
    page_module!("words.js"),
];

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
        "/style.css" => page(include_str!("../../web/style.css"), CSS),
        _ if MODULES.iter().any(|(p, _)| *p == path) => {
            let (_, body) = MODULES.iter().find(|(p, _)| *p == path).unwrap();
            page(body, JS)
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A module added to web/ and not to `MODULES` would be a 404 for the page.
    #[test]
    fn every_module_of_the_page_is_served() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/web");
        for entry in std::fs::read_dir(dir).unwrap() {
            let name = entry.unwrap().file_name().into_string().unwrap();
            if name.ends_with(".js") {
                let served = find(&format!("/{name}")).map(|a| a.body.len());
                assert!(
                    matches!(served, Ok(n) if n > 0),
                    "web/{name} is not served: add it to MODULES in src/web/assets.rs"
                );
            }
        }
        assert!(find("/nosuch.js").is_err());
    }
}
