//! The one cycle finder of the import checks (tests/layout.rs, tests/page_modules.rs).

use std::collections::BTreeMap;

/// A chain of edges of `graph` that comes back to where it started (first and
/// last the same node), the first one met walking the nodes in order; None
/// when there is none.
pub fn find_cycle<'g, E>(graph: &'g BTreeMap<String, E>) -> Option<Vec<String>>
where
    &'g E: IntoIterator<Item = &'g String>,
{
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        OnPath,
        Done,
    }
    fn walk<'g, E>(
        node: &'g str,
        graph: &'g BTreeMap<String, E>,
        marks: &mut BTreeMap<&'g str, Mark>,
        path: &mut Vec<&'g str>,
    ) -> Option<Vec<String>>
    where
        &'g E: IntoIterator<Item = &'g String>,
    {
        marks.insert(node, Mark::OnPath);
        path.push(node);
        for next in graph.get(node).into_iter().flatten() {
            match marks.get(next.as_str()) {
                Some(Mark::OnPath) => {
                    let start = path.iter().position(|n| *n == next.as_str()).unwrap();
                    let mut ring: Vec<String> =
                        path[start..].iter().map(|n| n.to_string()).collect();
                    ring.push(next.clone());
                    return Some(ring);
                }
                Some(Mark::Done) => {}
                None => {
                    if let Some(ring) = walk(next, graph, marks, path) {
                        return Some(ring);
                    }
                }
            }
        }
        path.pop();
        marks.insert(node, Mark::Done);
        None
    }
    let mut marks = BTreeMap::new();
    for node in graph.keys() {
        if !marks.contains_key(node.as_str()) {
            if let Some(ring) = walk(node, graph, &mut marks, &mut Vec::new()) {
                return Some(ring);
            }
        }
    }
    None
}
