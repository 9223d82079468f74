"""The live map: the operator's page of a swarm (snapshot, HTTP/SSE server, assets)."""
