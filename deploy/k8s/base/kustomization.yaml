# Calor's daemon on Kubernetes: one pod per daemon (StatefulSet), its saved
# domains on a PersistentVolumeClaim, native gRPC probes, a Service and a
# headless Service (pod calor-0 answers at calor-0.calor-headless:50051).
#   kubectl apply -k deploy/k8s/base      # CPU nodes
#   kubectl apply -k deploy/k8s/gpu       # GPU nodes (NVIDIA device plugin)
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
labels:
  - pairs:
      app.kubernetes.io/name: calor
    includeSelectors: true
resources:
  - statefulset.yaml
  - service.yaml
  - pdb.yaml
# The bearer token clients send. Replace `token` with your own before you
# deploy (e.g. head -c 32 /dev/urandom | base64 > token); TLS certificates
# can be added to the same secret (docs/deploy.md).
secretGenerator:
  - name: calor-auth
    files:
      - token
generatorOptions:
  disableNameSuffixHash: false
