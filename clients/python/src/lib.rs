//! `vesselsim._native`: the client library for Python. One class,
//! [`client::Client`], over the same `Connection` the Rust tools use (TCP
//! or shared memory, by URL); what the server sends comes back as
//! [`outputs`]' classes whose arrays are numpy arrays filled from Rust
//! buffers.

mod client;
mod outputs;

use pyo3::prelude::*;

pyo3::create_exception!(
    vesselsim,
    VesselsimError,
    pyo3::exceptions::PyRuntimeError,
    "The server refused the connection, the connection was lost, or a frame could not be read."
);

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<client::Client>()?;
    m.add_class::<outputs::ContactSample>()?;
    m.add_class::<outputs::DisplacementFrame>()?;
    m.add_class::<outputs::Scene>()?;
    m.add_class::<outputs::JointSample>()?;
    m.add_class::<outputs::InstrumentShapes>()?;
    m.add_class::<outputs::ErrorEstimate>()?;
    m.add_function(wrap_pyfunction!(client::connect, m)?)?;
    m.add("VesselsimError", m.py().get_type::<VesselsimError>())?;
    Ok(())
}
