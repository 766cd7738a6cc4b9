//! The browser view: the other peer view of the host, served over a websocket to the page in web/.
//! May import `app`, `arm`, `detect`, `geom`, `rl`, `stack`, `store`, `study` and `util`; never the other view (`tui`).
//!
//! The browser view: the session's scene served to any number of browsers (and
//! scripts) over a websocket, and their probes brought back to the core. The
//! protocol is docs/protocol.md; the page is web/.

pub mod assets;
pub mod domains;
pub mod protocol;
pub mod publish;
pub mod scene;
mod server;

use crate::app::host::View;
use crate::app::runtime::{Requests, Runtime};
use publish::Publisher;
use rand::Rng;
use scene::Store;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use tokio::sync::{mpsc, oneshot, watch};

/// The default address: loopback, so nothing else on the network reaches it.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// At most this many websocket connections without the token at once; the
/// next is closed at once with code 1013 and the reason.
pub const MAX_CLIENTS: usize = 64;
/// A node frame goes out as RFC 6455 fragments of at most this many bytes, so a
/// connection's send buffer holds a piece of it, not the largest node.
pub const FRAGMENT: usize = 16 * 1024;

/// What the server's tasks share with the thread that publishes.
pub struct Shared {
    /// Websocket connections open now (`MAX_CLIENTS`, the operator's aside).
    seats: Mutex<server::Seats>,
    /// Large messages are parsed one at a time, off the sockets' thread.
    parsing: tokio::sync::Semaphore,
    scene: Mutex<(Publisher, Store)>,
    /// The store's version after each change; writers wait on it.
    version: watch::Sender<u64>,
    requests: Requests,
    /// Random per process: a client that sees another one clears its scene.
    session: String,
    /// Needed on every request when not on loopback, and always for what moves
    /// the arm (a stacking confirmation or dispatch).
    token: String,
    loopback: bool,
    addr: SocketAddr,
    /// The operator's upgraded connections, to the thread that serves them.
    operators: mpsc::UnboundedSender<std::net::TcpStream>,
}

impl Shared {
    /// Runs `f` on the scene, then tells the writers if it changed.
    fn with_scene<T>(&self, f: impl FnOnce(&mut Publisher, &mut Store) -> T) -> T {
        let mut guard = self.scene.lock().unwrap_or_else(|p| p.into_inner());
        let (publisher, store) = &mut *guard;
        let before = store.version();
        let out = f(publisher, store);
        if store.version() != before {
            self.version.send_replace(store.version());
        }
        out
    }
}

/// A running server; dropping it stops it.
pub struct WebServer {
    shared: Arc<Shared>,
    /// The thread that accepts every connection, and the one that serves the
    /// operator's: each ends when told.
    threads: Vec<(oneshot::Sender<()>, std::thread::JoinHandle<()>)>,
}

#[derive(Debug, thiserror::Error)]
pub enum WebError {
    #[error("--web {addr}: cannot listen there: {cause} (another ibcdmp may hold it: pick another port with --web 127.0.0.1:PORT, or --no-web)")]
    Bind {
        addr: SocketAddr,
        cause: std::io::Error,
    },
    #[error("--web: {0}")]
    Runtime(std::io::Error),
}

impl WebServer {
    /// Listens on `addr` (port 0: any free port) and serves from a thread of its own.
    pub fn start(
        addr: SocketAddr,
        runtime: &Runtime,
        publisher: Publisher,
    ) -> Result<WebServer, WebError> {
        let listener =
            std::net::TcpListener::bind(addr).map_err(|cause| WebError::Bind { addr, cause })?;
        listener.set_nonblocking(true).map_err(WebError::Runtime)?;
        let addr = listener.local_addr().map_err(WebError::Runtime)?;
        let loopback = addr.ip().is_loopback();
        let mut rng = rand::thread_rng();
        let hex = |rng: &mut rand::rngs::ThreadRng, n: usize| -> String {
            (0..n).map(|_| format!("{:02x}", rng.gen::<u8>())).collect()
        };
        let (operators, handed) = mpsc::unbounded_channel();
        let shared = Arc::new(Shared {
            seats: Default::default(),
            parsing: tokio::sync::Semaphore::new(1),
            scene: Mutex::new((publisher, Store::default())),
            version: watch::channel(0).0,
            requests: runtime.requests(),
            session: hex(&mut rng, 8),
            token: hex(&mut rng, 24),
            loopback,
            addr,
            operators,
        });
        let serving = Arc::clone(&shared);
        let all = serve_on("web", move |stop| async move {
            match tokio::net::TcpListener::from_std(listener) {
                Ok(l) => server::serve(l, serving, stop).await,
                Err(e) => eprintln!("browser view: {e}"),
            }
        })?;
        let serving = Arc::clone(&shared);
        // The operator's page is read on a thread of its own: what the other
        // connections send cannot hold up its e-stop.
        let operators = serve_on("web-operator", move |stop| {
            server::serve_operators(handed, serving, stop)
        })?;
        let server = WebServer {
            shared,
            threads: vec![all, operators],
        };
        server.publish(runtime);
        Ok(server)
    }

    pub fn addr(&self) -> SocketAddr {
        self.shared.addr
    }

    /// The address to open, with the token (the page needs it to confirm a
    /// stacking plan; off loopback, for everything).
    pub fn url(&self) -> String {
        format!("http://{}/?token={}", self.shared.addr, self.shared.token)
    }

    /// Brings the scene up to date with the runtime's state (cheap when nothing changed).
    pub fn publish(&self, runtime: &Runtime) {
        self.shared.with_scene(|publisher, store| {
            publisher.publish(runtime.app(), &|id| runtime.recent_paths(id), store)
        });
    }
}

/// The browser view is one of the host's views.
impl View for WebServer {
    fn show(&mut self, runtime: &Runtime) {
        self.publish(runtime);
    }
}

impl Drop for WebServer {
    fn drop(&mut self) {
        for (stop, thread) in self.threads.drain(..) {
            let _ = stop.send(());
            let _ = thread.join();
        }
    }
}

/// `serve` on a runtime of its own, on a thread named `name`; the sender ends it.
fn serve_on<F: std::future::Future<Output = ()>>(
    name: &str,
    serve: impl FnOnce(oneshot::Receiver<()>) -> F + Send + 'static,
) -> Result<(oneshot::Sender<()>, std::thread::JoinHandle<()>), WebError> {
    let tokio = tokio::runtime::Builder::new_current_thread()
        .enable_io()
        .enable_time()
        .build()
        .map_err(WebError::Runtime)?;
    let (stop, stopped) = oneshot::channel();
    let thread = std::thread::Builder::new()
        .name(name.into())
        .spawn(move || tokio.block_on(serve(stopped)))
        .map_err(WebError::Runtime)?;
    Ok((stop, thread))
}

/// The publisher of a session: the preset's frame and the shipped demonstrations.
pub fn publisher(preset: &crate::rl::config::Preset) -> Publisher {
    let paths = crate::rl::demo::shipped_trials()
        .map(|trials| crate::rl::demo::build(&trials, preset).paths)
        .unwrap_or_default();
    Publisher::new(preset, paths)
}
