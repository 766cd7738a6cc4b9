//! Human demonstrations (paper section IV).
