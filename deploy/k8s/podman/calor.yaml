# The daemon as a Deployment with a PersistentVolumeClaim, for a real smoke
# test with `podman kube play` (podman 4.3 plays Deployments, not
# StatefulSets). Same container, probes and volume layout as ../base; the
# port is published on the host's loopback.
#   podman kube play --ulimit nofile=20000:20000 --ulimit nproc=32768:32768 deploy/k8s/podman/calor.yaml
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: calor-state
spec:
  accessModes: ["ReadWriteOnce"]
  resources:
    requests:
      storage: 1Gi
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: calor
  labels:
    app.kubernetes.io/name: calor
spec:
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: calor
  template:
    metadata:
      labels:
        app.kubernetes.io/name: calor
    spec:
      terminationGracePeriodSeconds: 60
      containers:
        - name: calor
          image: localhost/calor:test
          args:
            - serve
            - --listen=0.0.0.0:50051
            - --state-dir=/var/lib/calor/domains
            - --batch-dir=/var/lib/calor/batch
            - --drain=1
            - --metrics=0.0.0.0:9464
          ports:
            - name: grpc
              containerPort: 50051
              hostPort: 50351
              hostIP: 127.0.0.1
            - name: metrics
              containerPort: 9464
              hostPort: 50352
              hostIP: 127.0.0.1
          livenessProbe:
            grpc:
              port: 50051
            periodSeconds: 20
          securityContext:
            runAsNonRoot: true
            runAsUser: 10001
            allowPrivilegeEscalation: false
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: state
              mountPath: /var/lib/calor
      volumes:
        - name: state
          persistentVolumeClaim:
            claimName: calor-state
