"""The secure profile: certificates (make-certs.sh), Zenoh configs with mutual TLS and access control."""
