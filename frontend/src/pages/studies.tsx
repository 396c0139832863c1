// Studies: waiting for the studies API (POST/GET /studies) to land in the service.
export function StudiesPage() {
  return (
    <section>
      <h1>Studies</h1>
      <p>This service has no studies API yet; this page will list studies, their progress and their charts once it has.</p>
    </section>
  );
}
