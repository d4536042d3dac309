# In-cluster clients: calor:50051 (any ready daemon).
apiVersion: v1
kind: Service
metadata:
  name: calor
spec:
  selector: {}
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      appProtocol: grpc
---
# One daemon by name: calor-0.calor-headless.<namespace>.svc.cluster.local:50051.
# A CFD job couples to the same daemon for its whole run, so it names one.
# Prometheus scrapes each daemon's /metrics on the `metrics` port (the
# annotations are read by the common kubernetes_sd relabelling; with the
# Prometheus operator, a ServiceMonitor selects port `metrics`).
apiVersion: v1
kind: Service
metadata:
  name: calor-headless
  annotations:
    prometheus.io/scrape: "true"
    prometheus.io/port: "9464"
    prometheus.io/path: /metrics
spec:
  clusterIP: None
  selector: {}
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      appProtocol: grpc
    - name: metrics
      port: 9464
      targetPort: metrics
