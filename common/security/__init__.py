"""Security: certificates and the router's access-control list."""
