// Shows the server's version and health on the landing page.
(async () => {
  const out = document.getElementById('status');
  try {
    const [health, version] = await Promise.all(
      ['/healthz', '/api/v1/version'].map((u) => fetch(u).then((r) => r.json())));
    out.textContent = `HandLab ${version.version} (${version.commit}), database schema ` +
      `${version.schema_version}: ${health.status}`;
  } catch (e) {
    out.textContent = `The server did not answer: ${e.message}`;
  }
})();
